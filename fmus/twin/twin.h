/*
 * The native twins' FMI layer (docs/native-twins.md): what the generic FMI 2.0 and FMI 3.0 glue
 * (fmi2_glue.c, fmi3_glue.c), the one state machine (twin_state.c) and each model's FMI face
 * (plant_face.c, human_face.c, controller_face.c) share.
 *
 * The variable table is generated, per FMU, into comanip_variables.h from the modelDescription.xml
 * that the pythonfmu FMU of the same model is built with (orchestrator/native_build.py), so the two
 * FMUs can never disagree on a variable.  That header defines
 *
 *   CM_MODEL_IDENTIFIER       "ComanipPlant"
 *   CM_INSTANTIATION_TOKEN    the GUID (FMI 2.0) / instantiationToken (FMI 3.0) of the modelDescription
 *   CM_FMI_VERSION            2 or 3
 *   CM_N_VARIABLES            the number of variables
 *   CM_N_INPUTS, CM_N_OUTPUTS the Real (Float64) inputs and outputs, in the pythonfmu FMU's order
 *   CM_VAR_<name>             the index of variable <name> in CM_VARIABLES (e.g. CM_VAR_l1)
 *   static const cm_variable CM_VARIABLES[CM_N_VARIABLES]   in the modelDescription's order
 *   static const int CM_INPUT_INDEX[CM_N_INPUTS], CM_OUTPUT_INDEX[CM_N_OUTPUTS]
 *
 * An instance keeps one value per variable: real[i] for Real/Float64 variables, integer[i] for
 * Integer/Int32 ones (the other array's entry unused), indexed like CM_VARIABLES.
 *
 * C99, no globals but the generated constant table, no allocation after instantiation, no I/O but
 * the FMI logger.
 */
#ifndef COMANIP_TWIN_H
#define COMANIP_TWIN_H

#include <stddef.h>

#include "comanip_c.h"

typedef enum { CM_REAL = 0, CM_INTEGER = 1 } cm_type; /* Real/Float64, Integer/Int32 */
typedef enum { CM_PARAMETER = 0, CM_INPUT = 1, CM_OUTPUT = 2, CM_INDEPENDENT = 3 } cm_causality;
typedef enum { CM_FIXED = 0, CM_TUNABLE = 1, CM_DISCRETE = 2, CM_CONTINUOUS = 3 } cm_variability;

typedef struct {
    unsigned int vr;  /* valueReference */
    const char *name; /* "l1" */
    cm_type type;
    cm_causality causality;
    cm_variability variability;
    double start;     /* start value (Real), or 0 */
    int start_int;    /* start value (Integer), or 0 */
    int has_min, has_max;
    double min, max;  /* declared range (Integer ranges as doubles, exact) */
} cm_variable;

/* One model's FMI face: the Python slave script's (fmus/comanip_<model>.py) in C.  Every function gets the
 * model's state (model_size bytes, one struct with no pointers: an FMUstate is a copy of it) and the instance's
 * values; a refusal or failure returns its fault with the message in `why` (as the Python script logs it). */
typedef struct {
    size_t model_size;
    /* canHandleVariableCommunicationStepSize: 0 for the controller (only whole multiples of its h) */
    int variable_step;
    /* at instantiation, and after fmi2Reset: what the script's __init__ publishes (the plant: its outputs from the
     * start values' initial state); may be NULL */
    void (*construct)(void *model, double *real, const int *integer);
    /* fmi2ExitInitializationMode / fmi3ExitInitializationMode: the script's initialise() from the values set; may
     * write outputs into real[] */
    cm_fault (*initialise)(void *model, double *real, const int *integer, double t_start, cm_message *why);
    /* the FMU's fixed step h [s] after initialisation (the controller's parameter h), or 0: any step */
    double (*fixed_step)(const void *model);
    /* one step from t over h [s] (the script's step_outputs): inputs read from real[], outputs written to real[];
     * `changed`: a tunable parameter was set since the last step (the face retunes first) */
    cm_fault (*step)(void *model, double t, double h, double *real, const int *integer, int changed,
                     cm_message *why);
} cm_face;

/* each face file defines this one constant */
extern const cm_face CM_FACE;

#endif
