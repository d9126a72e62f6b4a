/*
 * The arm + load over one macro step (plant/integrator.py ArmPlant), its mass laws (plant/mass_laws.py
 * ExponentialMass, SquareWaveMass, PiecewiseLinearMass; plant/parameters.py mass_law_of) and its factory (plant/parameters.py make_plant) in C (docs/native-twins.md).
 *
 * State (theta1, theta2) [rad], (theta1', theta2') [rad/s]; inputs tau [N m], F_H [N] held over the step
 * (zero-order hold); `substeps` classical RK4 steps of eq. 6 per macro step, operation for operation as
 * ArmPlant.step (bit for bit on x86_64 Linux with glibc).
 *
 * C99, no globals, no allocation, no I/O; cm_arm_plant holds no pointer (an FMUstate is a copy of it).
 */
#ifndef COMANIP_ARM_PLANT_H
#define COMANIP_ARM_PLANT_H

#include "comanip_c.h"

#define CM_MAX_SUBSTEPS 1000 /* plant/integrator.py MAX_SUBSTEPS */
#define CM_MAX_MASS_POINTS 8 /* plant/parameters.py MAX_MASS_POINTS: the table law's breakpoints */
#define CM_MASS_EXPONENTIAL 0 /* m_law: plant/parameters.py MASS_LAWS' indices */
#define CM_MASS_SQUARE 1
#define CM_MASS_TABLE 2

/* PLANT_PARAMETERS (plant/parameters.py): arm [m, kg, kg m^2], initial angles [rad], the mass law m_law selects:
 * exponential m(t) = m_final + m_delta exp(-t / m_tau) [kg, s], square wave between m_a and m_b [kg] of period
 * m_period [s] from m_start [s], piecewise-linear table of m_points breakpoints (m_t[k] [s], m_m[k] [kg]);
 * RK4 steps per macro step */
typedef struct {
    double l1, l2, m1, m2, J1, J2, q1_0, q2_0, m_final, m_delta, m_tau;
    int m_law;
    double m_a, m_b, m_period, m_start;
    int m_points;
    double m_t[CM_MAX_MASS_POINTS], m_m[CM_MAX_MASS_POINTS];
    int substeps;
} cm_plant_params;

/* ArmPlant's state */
typedef struct {
    /* ArmPlant.constants: l1, l2 [m]; M11, M22, k [kg m^2] of eq. 32 (arm_constants); l1^2, l2^2, l1 l2 [m^2] */
    double l1, l2, m11, m22, k, l11, l22, l12;
    double m_final, m_delta, m_tau; /* ExponentialMass [kg, kg, s] */
    int m_law;                      /* which law: CM_MASS_EXPONENTIAL, CM_MASS_SQUARE, CM_MASS_TABLE */
    double m_a, m_b, m_period, m_start; /* SquareWaveMass [kg, kg, s, s] */
    int m_points;                   /* PiecewiseLinearMass: the breakpoints used, times [s], masses [kg] */
    double m_t[CM_MAX_MASS_POINTS], m_m[CM_MAX_MASS_POINTS];
    int substeps;
    double q1_0, q2_0, dq1_0, dq2_0; /* q0 [rad], dq0 [rad/s] (reset) */
    /* ArmPlant._pose: q [rad], q' [rad/s], sin/cos of theta1, theta2, load position x, y [m], velocity x' = J q'
     * [m/s] (eq. 35) */
    double th1, th2, dth1, dth2, s1, c1, s2, c2, x, y, vx, vy;
    /* ArmPlant._mass_next (None: known == 0): the last stage's time [s] and A's mass terms a11, a22, k_m
     * [kg m^2] and a11 a22 there, for the next step's first stage */
    int known;
    double known_t, known_a11, known_a22, known_km, known_p;
    /* ArmPlant._outputs (None: has_outputs == 0): the last step's outputs, PLANT_OUTPUTS' order */
    int has_outputs;
    double outputs[9];
} cm_arm_plant;

/* make_plant: ArmParams (check_arm) -> mass_law_of -> ArmPlant (substeps, q0), then reset */
cm_fault cm_arm_plant_init(cm_arm_plant *p, const cm_plant_params *v, cm_message *why);
/* ArmPlant.reset: back to q0, dq0, no step yet */
void cm_arm_plant_reset(cm_arm_plant *p);
/* ArmPlant.set_state: q = (th1, th2) [rad], q' = (dth1, dth2) [rad/s]; the pose's terms follow */
void cm_arm_plant_set_state(cm_arm_plant *p, double th1, double th2, double dth1, double dth2);
/* ArmPlant.mass / the mass law's __call__: m(t) [kg] into *m; CM_FAULT_FAILED "math range error" where
 * Python's math.exp raises OverflowError (t far below 0) */
cm_fault cm_arm_plant_mass(const cm_arm_plant *p, double t, double *m, cm_message *why);
/* ArmPlant.outputs(t): q, q', x, y, m(t), F_load (PLANT_OUTPUTS' order); m(t) as C computes it (an infinity where
 * Python raises OverflowError: cm_arm_plant_mass tells) */
void cm_arm_plant_outputs(const cm_arm_plant *p, double t, double out[9]);
/* ArmPlant.step: from t over h [s] with tau [N m], F_H [N] held; out = the outputs at t + h (untouched on a fault).
 * CM_FAULT_DIVERGED (PlantDiverged): the state is unchanged.  h == 0: CM_FAULT_FAILED "float division by zero"
 * (Python's ZeroDivisionError, raised after it has stored the new pose: so does C). */
cm_fault cm_arm_plant_step(cm_arm_plant *p, double t, double h, double tau1, double tau2, double fx, double fy,
                           double out[9], cm_message *why);

#endif
