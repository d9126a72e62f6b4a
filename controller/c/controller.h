/*
 * The estimate/scale controller (controller/controller.py EstimateScaleController), its estimator chain
 * (controller/estimator.py) and its parameters' checks (controller/parameters.py controller_params) in C
 * (docs/native-twins.md).  Sampled at the macro step h: q''_k = (q'_k - q'_{k-1}) / h, tau_lin = M_R q'' + D_R
 * (eq. 7), in E/S mode the estimation window (eqs. 11-13, 27) and the amplification F_R = Psi F_hat_H
 * (eqs. 27, 31), tau = tau_lin + J^T F_R.
 *
 * C99, no globals, no allocation, no I/O; cm_controller holds no pointer (an FMUstate is a copy of it).
 */
#ifndef COMANIP_CONTROLLER_H
#define COMANIP_CONTROLLER_H

#include "comanip_c.h"

#define CM_MAX_P 5           /* controller/parameters.py MAX_P */
#define CM_MAX_DELAY_STEPS 4 /* controller/controller.py MAX_DELAY_STEPS */
#define CM_MODE_BASELINE 0   /* H + LC */
#define CM_MODE_ES 1         /* E/S */
#define CM_FIRST_SAMPLE_SKIP 0  /* a window's first samples apply -K_0 eta only */
#define CM_FIRST_SAMPLE_STALE 1 /* ... -K_0 eta - K_1 x'' with the stale x'' they show */

/* CONTROLLER_PARAMETERS: nominal arm [m, kg, kg m^2], p, K_0..K_5 (those above K_p ignored), T, T0 [s], Phi,
 * M_min, M_max [kg], h [s], mode, delay_steps, F_H_max [N], first_sample (CM_FIRST_SAMPLE_SKIP or _STALE) */
typedef struct {
    double l1, l2, m1, m2, J1, J2;
    int p;
    double K[6];
    double T, T0, Phi, M_min, M_max, h;
    int mode, delay_steps;
    double F_H_max;
    int first_sample;
} cm_controller_params;

/* EstimateScaleController */
typedef struct {
    cm_controller_params params; /* as validated (the last retune's) */
    /* EstimateScaleController.constants (bound by retune) */
    double l1, l2, m11, m22, k; /* nominal arm: l1, l2 [m]; M11, M22, k [kg m^2] of eq. 32 */
    double h, t_start;          /* [s] */
    int baseline;               /* mode == MODE_BASELINE */
    double n_T, n_T0;           /* N_T, N_T0 [steps]: integers held exactly in doubles (round() of a double) */
    int D;                      /* delay_steps D^ */
    double M_min;               /* [kg] */
    double psi, f_bound, tau_bound; /* Psi (eq. 31), |F_hat| bound [N], |tau_i| bound [N m] */
    /* the estimators (IntegratorChainEstimator, both axes), fixed at construction: gains K_0..K_p, their h [s] */
    int p;
    double gains[CM_MAX_P + 1];
    double est_h;
    double eta_x[CM_MAX_P], eta_y[CM_MAX_P]; /* eta, eta', ..., eta^(p-1) per axis (state) */
    int has_prev;                            /* prev_dq None: 0 */
    double prev_dq1, prev_dq2;               /* the last sampled q' [rad/s] */
    double hold_x, hold_y;                   /* F_hat_H held for the amplification [N] */
    int n_sent;                              /* len(sent_x) = delay_steps + 1 at reset */
    double sent_x[CM_MAX_DELAY_STEPS + 1], sent_y[CM_MAX_DELAY_STEPS + 1]; /* F_R of steps k-1-D^ .. k-1 [N] */
    int stale; /* first_sample == CM_FIRST_SAMPLE_STALE (bound by retune) */
} cm_controller;

/* controller_params' checks, in Python's order (p; the arm; mode; delay_steps; check_schedule; delay_steps < N_T0;
 * check_gains; F_H_max; first_sample) */
cm_fault cm_controller_params_check(const cm_controller_params *v, cm_message *why);
/* EstimateScaleController(controller_params(v), t_start): the checks, then construct and reset */
cm_fault cm_controller_init(cm_controller *c, const cm_controller_params *v, double t_start, cm_message *why);
/* retune(controller_params(v)): new Psi, bounds, arm, schedule; the estimators' gains and h, and the predictor's
 * length, stay the construction's (as in Python); on a fault *c is unchanged */
cm_fault cm_controller_retune(cm_controller *c, const cm_controller_params *v, cm_message *why);
/* reset: chains to 0, no previous sample, holds and forces in flight 0 */
void cm_controller_reset(cm_controller *c);
/* step(t, q1, q2, dq1, dq2) -> out = tau1, tau2 [N m], F_hat_x, F_hat_y, F_R_x, F_R_y [N], phase (0.0/1.0).
 * Faults: CM_FAULT_INPUT (non-finite input), CM_FAULT_DIVERGED (singular J, an estimate or torque beyond its
 * bound), CM_FAULT_FAILED (Python's own errors: "math domain error", "cannot convert float ... to integer").
 * Python updates its state before it raises a bound's ControllerFault: so does C; out is written only on CM_OK. */
cm_fault cm_controller_step(cm_controller *c, double t, double q1, double q2, double dq1, double dq2, double out[7],
                            cm_message *why);

#endif
