/* Generated from plant/ranges.py (c_header) into plant/c/comanip_ranges.h: do not edit;
 * tests/test_parameter_table.py checks that it is the table's. */
#ifndef COMANIP_RANGES_H
#define COMANIP_RANGES_H

#define CM_PLANT_M_LAW_MIN 0
#define CM_PLANT_M_LAW_MAX 2
#define CM_PLANT_M_POINTS_MIN 1
#define CM_PLANT_M_POINTS_MAX 8
#define CM_PLANT_SUBSTEPS_MIN 1
#define CM_PLANT_SUBSTEPS_MAX 1000
#define CM_CONTROLLER_P_MIN 1
#define CM_CONTROLLER_P_MAX 5
#define CM_CONTROLLER_MODE_MIN 0
#define CM_CONTROLLER_MODE_MAX 1
#define CM_CONTROLLER_DELAY_STEPS_MIN 0
#define CM_CONTROLLER_DELAY_STEPS_MAX 4
#define CM_CONTROLLER_FIRST_SAMPLE_MIN 0
#define CM_CONTROLLER_FIRST_SAMPLE_MAX 1

#define CM_MAX_SUBSTEPS 1000
#define CM_MAX_P 5
#define CM_MAX_DELAY_STEPS 4
#define CM_MAX_MASS_POINTS 8

#endif
