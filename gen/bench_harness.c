/* C side of `python -m gen.bench`: times one kernel, ours (the generated C of robot ROBOT) or
 * Pinocchio's (gen/bench_pinocchio.cpp), over pre-generated random states, or checks that the
 * two agree.
 *
 * Build: cc -DROBOT=panda -DROBOT_HEADER='"panda_dynamics.h"' ..., linked with the generated
 * NAME_dynamics.c and Pinocchio's object.
 * Usage: bench time ours|pinocchio QUANTITY MODEL.txt STATES.bin CALLS   -> "ns_per_call checksum"
 *        bench check MODEL.txt STATES.bin                               -> "QUANTITY max_rel_error" lines
 * STATES.bin: int32 count, int32 ndof, then count x (q, qd, qdd) doubles. */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include ROBOT_HEADER

#define PASTE_(a, b) a##_##b
#define PASTE(a, b) PASTE_(a, b)
#define OURS(quantity) PASTE(ROBOT, quantity)

int pin_load(const char *path);
void pin_inverse_dynamics(const double *q, const double *qd, const double *qdd, double *tau);
void pin_mass_matrix(const double *q, double *m);
void pin_coriolis(const double *q, const double *qd, double *v);
void pin_gravity(const double *q, double *g);

#ifdef WITHOUT_PINOCCHIO /* --skip-pinocchio: our side only */
int pin_load(const char *path) { (void)path; return 0; }
void pin_inverse_dynamics(const double *q, const double *qd, const double *qdd, double *tau) {
  (void)q; (void)qd; (void)qdd; (void)tau; abort();
}
void pin_mass_matrix(const double *q, double *m) { (void)q; (void)m; abort(); }
void pin_coriolis(const double *q, const double *qd, double *v) { (void)q; (void)qd; (void)v; abort(); }
void pin_gravity(const double *q, double *g) { (void)q; (void)g; abort(); }
#endif

typedef void (*kernel)(const double *q, const double *qd, const double *qdd, double *out);

static void ours_inverse_dynamics(const double *q, const double *qd, const double *qdd, double *out) {
  OURS(inverse_dynamics)(q, qd, qdd, out);
}
static void ours_mass_matrix(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qd; (void)qdd; OURS(mass_matrix)(q, out);
}
static void ours_coriolis(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qdd; OURS(coriolis)(q, qd, out);
}
static void ours_gravity(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qd; (void)qdd; OURS(gravity)(q, out);
}
static void theirs_inverse_dynamics(const double *q, const double *qd, const double *qdd, double *out) {
  pin_inverse_dynamics(q, qd, qdd, out);
}
static void theirs_mass_matrix(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qd; (void)qdd; pin_mass_matrix(q, out);
}
static void theirs_coriolis(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qdd; pin_coriolis(q, qd, out);
}
static void theirs_gravity(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qd; (void)qdd; pin_gravity(q, out);
}

static const char *const QUANTITIES[4] = {"inverse_dynamics", "mass_matrix", "coriolis", "gravity"};
static const kernel OURS_KERNELS[4] = {ours_inverse_dynamics, ours_mass_matrix, ours_coriolis, ours_gravity};
static const kernel THEIR_KERNELS[4] = {theirs_inverse_dynamics, theirs_mass_matrix, theirs_coriolis, theirs_gravity};

/* The measured loop; callgrind collects only inside it (--toggle-collect=run_kernel*). */
__attribute__((noinline)) double run_kernel(kernel k, const double *states, long count, long calls, int n,
                                            double *out) {
  double checksum = 0.0;
  long s = 0;
  for (long i = 0; i < calls; ++i) {
    const double *x = states + 3L * n * s;
    k(x, x + n, x + 2 * n, out);
    checksum += out[0];
    if (++s == count) s = 0;
  }
  return checksum;
}

static double *read_states(const char *path, long *count, int *n) {
  FILE *file = fopen(path, "rb");
  int header[2];
  double *states;
  if (!file || fread(header, sizeof header, 1, file) != 1) {
    fprintf(stderr, "%s: cannot read states\n", path);
    exit(2);
  }
  *count = header[0];
  *n = header[1];
  states = malloc(sizeof(double) * 3 * (size_t)header[0] * (size_t)header[1]);
  if (fread(states, sizeof(double) * 3 * (size_t)*n, (size_t)*count, file) != (size_t)*count) {
    fprintf(stderr, "%s: truncated\n", path);
    exit(2);
  }
  fclose(file);
  return states;
}

static int quantity_index(const char *name) {
  for (int k = 0; k < 4; ++k)
    if (strcmp(name, QUANTITIES[k]) == 0) return k;
  fprintf(stderr, "unknown quantity %s\n", name);
  exit(2);
}

static void load(const char *model) {
  if (pin_load(model) != ROBOT_NDOF_VALUE) {
    fprintf(stderr, "%s: cannot load a %d-DOF Pinocchio model\n", model, ROBOT_NDOF_VALUE);
    exit(2);
  }
}

/* Max |ours - Pinocchio| / max(1, max |Pinocchio|) per quantity over all states (M: upper
 * triangle, which is all crba computes; ours is row-major, Pinocchio's column-major). */
static int check(const char *model, const char *states_path) {
  long count;
  int n;
  double *states = read_states(states_path, &count, &n);
  double ours[ROBOT_NDOF_VALUE * ROBOT_NDOF_VALUE], theirs[ROBOT_NDOF_VALUE * ROBOT_NDOF_VALUE];
  load(model);
  for (int k = 0; k < 4; ++k) {
    double error = 0.0, scale = 1.0;
    for (long s = 0; s < count; ++s) {
      const double *x = states + 3L * n * s;
      OURS_KERNELS[k](x, x + n, x + 2 * n, ours);
      THEIR_KERNELS[k](x, x + n, x + 2 * n, theirs);
      for (int r = 0; r < n; ++r)
        for (int c = (k == 1 ? r : 0); c < (k == 1 ? n : 1); ++c) {
          double a = k == 1 ? ours[r * n + c] : ours[r], b = k == 1 ? theirs[c * n + r] : theirs[r];
          if (fabs(a - b) > error) error = fabs(a - b);
          if (fabs(b) > scale) scale = fabs(b);
        }
    }
    printf("%s %.3e\n", QUANTITIES[k], error / scale);
  }
  return 0;
}

int main(int argc, char **argv) {
  long count, calls;
  int n, k;
  double *states, out[ROBOT_NDOF_VALUE * ROBOT_NDOF_VALUE], checksum;
  struct timespec start, stop;
  if (argc == 4 && strcmp(argv[1], "check") == 0) return check(argv[2], argv[3]);
  if (argc != 7 || strcmp(argv[1], "time") != 0) {
    fprintf(stderr, "usage: %s time ours|pinocchio QUANTITY MODEL.txt STATES.bin CALLS | check MODEL.txt STATES.bin\n", argv[0]);
    return 2;
  }
  k = quantity_index(argv[3]);
  states = read_states(argv[5], &count, &n);
  calls = atol(argv[6]);
  kernel chosen = strcmp(argv[2], "ours") == 0 ? OURS_KERNELS[k] : THEIR_KERNELS[k];
  if (chosen == THEIR_KERNELS[k]) load(argv[4]);
  run_kernel(chosen, states, count, count < calls ? count : calls, n, out); /* warm-up */
  clock_gettime(CLOCK_MONOTONIC, &start);
  checksum = run_kernel(chosen, states, count, calls, n, out);
  clock_gettime(CLOCK_MONOTONIC, &stop);
  printf("%.3f %.17g\n", ((stop.tv_sec - start.tv_sec) * 1e9 + (stop.tv_nsec - start.tv_nsec)) / (double)calls, checksum);
  return 0;
}
