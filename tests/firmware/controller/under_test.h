/* The controller the C tests build against: generated/wam7 (double) or, with -DFLOAT_BUILD, a
 * `python -m gen wam7 --precision float` folder (wam7_float_, float), named through these macros so
 * that one test program covers both; the simulated arm (model_plant.c) stays double in both. */
#ifndef UNDER_TEST_H
#define UNDER_TEST_H

#ifdef FLOAT_BUILD
#include "wam7_float_controller.h"
typedef float real;
#define CTL(name) wam7_float_controller_##name /* the controller's functions and types */
#define DYN(name) wam7_float_##name            /* the build's dynamics */
#define K(name) WAM7_FLOAT_##name              /* its macros and codes */
typedef wam7_float_controller controller_t;
#define REAL_EPSILON 1.1920929e-7
#define HUGE_SPEED 1e30f /* finite, but its square overflows */
#else
#include "wam7_controller.h"
typedef double real;
#define CTL(name) wam7_controller_##name
#define DYN(name) wam7_##name
#define K(name) WAM7_##name
typedef wam7_controller controller_t;
#define REAL_EPSILON 2.220446049250313e-16
#define HUGE_SPEED 1e300
#endif

typedef CTL(config) config_t;
typedef CTL(status) status_t;

#endif /* UNDER_TEST_H */
