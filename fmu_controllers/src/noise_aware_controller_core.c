/* NoiseAwareRegionController: the proposed region tracking controller (37) fed the observer's
 * predicted pose, with the band tightened by the sensor's accuracy (issue 14; derivation in
 * controllers/noise_aware_region_controller.py), as a model core. */
#define CTL_LAW         0
#define CTL_NOISE_AWARE 1
#include "filtered_backstepping_core.h"
