/*
 * What the parts of comanip's FMI 3.0 shim share (fmi3_shim.c: the API; fmi3_table.c: the build's table;
 * fmi_states.c: the state machine, the FMI 2.0 shim's too; python_host.h: Python and the wrapper, the FMI 2.0
 * shim's too).
 */
#ifndef COMANIP_FMI3_SHIM_H
#define COMANIP_FMI3_SHIM_H

#include <stddef.h>
#include <stdint.h>

/* The types of FMI 3.0 variables, in the order of fmi3Functions.h's getters. */
enum {
    V_FLOAT32, V_FLOAT64, V_INT8, V_UINT8, V_INT16, V_UINT16, V_INT32, V_UINT32, V_INT64, V_UINT64,
    V_BOOLEAN, V_STRING, V_BINARY, V_CLOCK, N_VTYPES
};
extern const char *const VTYPE_NAMES[N_VTYPES]; /* "Float64", ... as the modelDescription names them */

typedef struct Table3 Table3;

/* ---- fmi3_table.c: resources/comanip_fmi3_table.txt, written by comanip.orchestrator.fmu_build:
 *   token <instantiationToken>
 *   <Float64|Int32|...> <valueReference> <name>      one line per variable (all scalars) */
Table3 *load_table3(const char *resources_dir); /* NULL: no table (another build) or unreadable */
void free_table3(Table3 *t);
const char *table3_token(const Table3 *t);
/* the variable with valueReference vr: its type (V_*) and name, or -1 */
int table3_find(const Table3 *t, uint32_t vr, const char **name);

#endif
