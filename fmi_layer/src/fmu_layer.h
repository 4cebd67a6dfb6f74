/*
 * The FMI layer shared by every model core and by both FMI versions: the instance, the one
 * state machine with its call-legality table, variable access by value reference, the
 * communication step, FMU states (an id table: handles are never addresses) and their
 * serialisation. No FMI types here: fmi2.c and fmi3.c only translate types, callbacks and
 * function names, and the model core (fmu_model.h) computes.
 *
 * Status codes are FMI's numbers (OK 0, Warning 1, Error 3), so the wrappers cast them.
 */
#ifndef FMU_LAYER_H
#define FMU_LAYER_H

#include <stddef.h>
#include <stdint.h>

#include "fmu_model.h"

enum { FMU_OK = 0, FMU_WARNING = 1, FMU_ERROR = 3 };
enum { FMU_LOG_OK = 0, FMU_LOG_WARNING = 1, FMU_LOG_ERROR = 3 };

/* States of the machine (FMI 2.0 section 4.2.4, FMI 3.0 section 4.2 without event and
 * configuration modes; "step" is FMI 2's stepComplete and FMI 3's stepMode). */
enum {
    FMU_S_INSTANTIATED = 1 << 0,
    FMU_S_INIT = 1 << 1,
    FMU_S_STEP = 1 << 2,
    FMU_S_TERMINATED = 1 << 3,
    FMU_S_ERROR = 1 << 4,
    FMU_S_FATAL = 1 << 5
};

/* The calls whose legality depends on the state (one row each in the table of fmu_layer.c). */
typedef enum {
    FMU_CALL_SETUP_EXPERIMENT,
    FMU_CALL_ENTER_INIT,
    FMU_CALL_EXIT_INIT,
    FMU_CALL_ENTER_STEP_MODE,
    FMU_CALL_TERMINATE,
    FMU_CALL_RESET,
    FMU_CALL_GET,
    FMU_CALL_SET,
    FMU_CALL_DO_STEP,
    FMU_CALL_GET_STATE,
    FMU_CALL_SET_STATE,
    FMU_CALL_ANY,
    FMU_N_CALLS
} fmu_call_t;

/* The layer's part of an FMU state. */
typedef struct {
    int32_t fsm;
    int32_t outputs_valid; /* the model is initialised and its outputs are current */
    double start_time;     /* s */
} fmu_frame_t;

typedef struct {
    uintptr_t handle; /* what the importer holds; never an address */
    void *snapshot;   /* fmu_frame_t, the model's data, then each String (see fmu_layer.c) */
    size_t size;      /* bytes of snapshot */
} fmu_state_entry_t;

/* The runs of consecutive value references of the last Real get array and the class of each
 * run's first one: a host reads its outputs with the same array at every step, and the split (a
 * function of the value references and the model's fixed table only) is made once (fmu_layer.c).
 * Not for sets: a host sets each connection's inputs with an array of its own. */
#define FMU_RUNS_MAX_VRS 256
#define FMU_RUNS_MAX     64
typedef struct {
    size_t n, n_runs; /* n = 0: nothing kept */
    unsigned vr[FMU_RUNS_MAX_VRS];
    uint32_t len[FMU_RUNS_MAX];
    int32_t cls[FMU_RUNS_MAX];
} fmu_runs_t;

struct fmu_instance;
typedef void (*fmu_log_fn)(struct fmu_instance *inst, int level, const char *category, const char *message);
typedef void *(*fmu_alloc_fn)(void *env, size_t size); /* zeroed memory */
typedef void (*fmu_free_fn)(void *env, void *ptr);

typedef struct fmu_instance {
    fmu_frame_t f;
    void *data;      /* FMU_MODEL.data_size bytes */
    char **strings;  /* FMU_MODEL.n_strings values owned by the instance (NULL if none) */
    int fmi_version; /* 2 or 3 */
    int logging_on;
    int stop_defined;
    double stop_time; /* s, if stop_defined */
    fmu_log_fn log;
    fmu_alloc_fn alloc;
    fmu_free_fn release;
    void *env;                 /* the wrapper's environment for alloc/release */
    fmu_state_entry_t *states; /* FMU states handed out by this instance */
    size_t n_states, cap_states;
    char name[128];
    char err[640];
    fmu_runs_t get_runs; /* of fmu_get_real */
} fmu_instance_t;

/* Log (errors and warnings always; OK-level messages only with logging on). */
void fmu_log(fmu_instance_t *inst, int level, const char *category, const char *fmt, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 4, 5)))
#endif
    ;

/* The wrapper sets log, alloc, release and env, then calls fmu_layer_init (0, or -1 if out of
 * memory). fmu_layer_free releases the states and the model data, not the instance. */
int fmu_layer_init(fmu_instance_t *inst, int fmi_version, const char *name, int logging_on);
void fmu_layer_free(fmu_instance_t *inst);
const char *fmu_model_identifier(int fmi_version);

int fmu_set_debug_logging(fmu_instance_t *inst, const char *fn, int on, size_t n, const char *const categories[]);
int fmu_setup_experiment(fmu_instance_t *inst, const char *fn, double start, int stop_defined, double stop);
int fmu_enter_init(fmu_instance_t *inst, const char *fn);
int fmu_exit_init(fmu_instance_t *inst, const char *fn);
int fmu_enter_step_mode(fmu_instance_t *inst, const char *fn);
int fmu_terminate(fmu_instance_t *inst, const char *fn);
int fmu_reset(fmu_instance_t *inst, const char *fn);

int fmu_get_real(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, double v[]);
int fmu_set_real(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const double v[]);
int fmu_get_int(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, int32_t v[]);
int fmu_set_int(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const int32_t v[]);
/* Booleans as 0/1 ints (FMI 3's bool arrays are converted by fmi3.c in chunks). */
int fmu_get_bool(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, int v[]);
int fmu_set_bool(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const int v[]);

/* String parameters: get hands out the instance's own copy (valid until the variable is set
 * again, the instance is reset or restored, or freed); set copies the host's text. */
int fmu_get_string(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const char *v[]);
int fmu_set_string(fmu_instance_t *inst, const char *fn, const unsigned vr[], size_t n, const char *const v[]);

int fmu_do_step(fmu_instance_t *inst, const char *fn, double t, double h);
double fmu_time(const fmu_instance_t *inst);

int fmu_get_state(fmu_instance_t *inst, const char *fn, void **state);
int fmu_set_state(fmu_instance_t *inst, const char *fn, const void *state);
int fmu_free_state(fmu_instance_t *inst, const char *fn, void **state);
int fmu_serialized_size(fmu_instance_t *inst, const char *fn, const void *state, size_t *size);
int fmu_serialize(fmu_instance_t *inst, const char *fn, const void *state, unsigned char *buf, size_t size);
int fmu_deserialize(fmu_instance_t *inst, const char *fn, const unsigned char *buf, size_t size, void **state);

/* A call that this FMU does not support: log and FMU_ERROR. */
int fmu_unsupported(fmu_instance_t *inst, const char *fn, const char *why);

#endif
