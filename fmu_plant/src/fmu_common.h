/*
 * What the FMI 2.0 and FMI 3.0 layers share: the instance, access to variables by value
 * reference, the registry of FMU states handed out, and their (de)serialisation.
 * No FMI types here; no physics here (that is model.c). Each layer keeps its own state
 * machine in `fsm` and decides which call is legal when.
 */
#ifndef REXROV_FMU_COMMON_H
#define REXROV_FMU_COMMON_H

#include <stddef.h>
#include <stdint.h>

#include "model.h"

enum { FMU_LOG_OK = 0, FMU_LOG_WARNING = 1, FMU_LOG_ERROR = 3 };

/* Variable classes (what a value reference points at). */
enum { VAR_UNKNOWN = -1, VAR_TIME = 0, VAR_INPUT = 1, VAR_OUTPUT = 2, VAR_PARAMETER = 3 };

struct fmu_instance;
typedef void (*fmu_log_fn)(struct fmu_instance *inst, int level, const char *category, const char *message);
typedef void *(*fmu_alloc_fn)(void *env, size_t size);
typedef void (*fmu_free_fn)(void *env, void *ptr);

typedef struct {
    model_t model;
    int fsm;                    /* the layer's state machine state */
    int outputs_valid;          /* initial outputs computed in initialisation mode */
} fmu_snapshot_t;

typedef struct fmu_instance {
    fmu_snapshot_t s;           /* everything an FMU state restores */
    int logging_on;
    double start_time;
    fmu_log_fn log;
    fmu_alloc_fn alloc;
    fmu_free_fn release;
    void *env;                  /* the layer's callbacks / environment */
    void *importer_env;         /* the importer's environment pointer */
    void **owned;               /* FMU states handed out by this instance */
    size_t n_owned, cap_owned;
    char name[128];
    char err[MODEL_ERR_LEN];
} fmu_instance_t;

/* Log (errors and warnings always; OK-level messages only with logging on). */
void fmu_log(fmu_instance_t *inst, int level, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

void fmu_init_instance(fmu_instance_t *inst, const char *name);

int fmu_class_real(unsigned vr);
int fmu_class_int(unsigned vr);
int fmu_class_bool(unsigned vr);

/* Values (0 ok; -1 with inst->err set). Outputs read the model's current outputs. */
int fmu_get_real(fmu_instance_t *inst, unsigned vr, double *value);
int fmu_set_real(fmu_instance_t *inst, unsigned vr, double value);
int fmu_get_int(fmu_instance_t *inst, unsigned vr, int *value);
int fmu_set_int(fmu_instance_t *inst, unsigned vr, int value);
int fmu_get_bool(fmu_instance_t *inst, unsigned vr, int *value);
int fmu_set_bool(fmu_instance_t *inst, unsigned vr, int value);

/* Communication step: checks t against the FMU's time and h > 0, then steps the model. */
int fmu_check_step(fmu_instance_t *inst, double t, double h, int64_t *h_ns);

/* FMU states. *state may be NULL (new) or a state this instance handed out (overwritten). */
int fmu_get_state(fmu_instance_t *inst, void **state);
int fmu_set_state(fmu_instance_t *inst, const void *state);
int fmu_free_state(fmu_instance_t *inst, void **state);
size_t fmu_serialized_size(void);
int fmu_serialize(fmu_instance_t *inst, const void *state, unsigned char *buf, size_t size);
int fmu_deserialize(fmu_instance_t *inst, const unsigned char *buf, size_t size, void **state,
                    int (*valid_fsm)(int fsm));
void fmu_free_all_states(fmu_instance_t *inst);

#endif
