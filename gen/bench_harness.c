/* C side of `python -m gen.bench`: times one kernel, ours (the generated C of robot ROBOT),
 * Pinocchio's library (gen/bench_pinocchio.cpp) or Pinocchio's generated code (the peer,
 * gen/bench_peer.py), over pre-generated random states, or checks that they agree.
 *
 * Build: cc -DROBOT=panda -DROBOT_HEADER='"panda_dynamics.h"' -DROBOT_NDOF_VALUE=7 ..., linked with
 * the generated folder's sources (NAME_dynamics.c, NAME_regressor.c, ...) and Pinocchio's object; -DWITH_TERMS -DROBOT_NPARAMS_VALUE=70
 * -DROBOT_NBASE_VALUE=43 when the folder has the Coriolis matrix and the regressors (the
 * recursive derivation), -DWITHOUT_PINOCCHIO for our side alone, -DWITH_PEER with the peer's
 * object (peer_QUANTITY, CasADi's calling convention).
 * Usage: bench time ours|pinocchio|peer QUANTITY MODEL.txt STATES.bin CALLS
 *                                            -> "wall_ns_per_call cpu_ns_per_call checksum"
 *        bench check MODEL.txt STATES.bin PARAMETERS.bin
 *             -> "QUANTITY max_rel_error" lines (ours), then "peer.QUANTITY max_rel_error" (with the peer)
 * STATES.bin: int32 count, int32 ndof, then count x (q, qd, qdd) doubles. PARAMETERS.bin: our
 * parameters pi (NPARAMS doubles) then the base parameters beta = K pi (NBASE doubles). */
#define _POSIX_C_SOURCE 200112L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include ROBOT_HEADER

#define PASTE_(a, b) a##_##b
#define PASTE(a, b) PASTE_(a, b)
#define OURS(quantity) PASTE(ROBOT, quantity)
#define N ROBOT_NDOF_VALUE
#ifndef WITH_TERMS
#define ROBOT_NPARAMS_VALUE (10 * N)
#define ROBOT_NBASE_VALUE 0
#endif
#define OUTPUT_SIZE (N * ROBOT_NPARAMS_VALUE > N * N ? N * ROBOT_NPARAMS_VALUE : N * N)

int pin_load(const char *path);
void pin_inverse_dynamics(const double *q, const double *qd, const double *qdd, double *tau);
void pin_mass_matrix(const double *q, double *m);
void pin_coriolis(const double *q, const double *qd, double *v);
void pin_bias(const double *q, const double *qd, double *bias);
void pin_gravity(const double *q, double *g);
void pin_coriolis_matrix(const double *q, const double *qd, double *c);
void pin_regressor(const double *q, const double *qd, const double *qdd, double *y);

#ifdef WITHOUT_PINOCCHIO /* --skip-pinocchio: our side only */
int pin_load(const char *path) { (void)path; return 0; }
void pin_inverse_dynamics(const double *q, const double *qd, const double *qdd, double *tau) {
  (void)q; (void)qd; (void)qdd; (void)tau; abort();
}
void pin_mass_matrix(const double *q, double *m) { (void)q; (void)m; abort(); }
void pin_coriolis(const double *q, const double *qd, double *v) { (void)q; (void)qd; (void)v; abort(); }
void pin_bias(const double *q, const double *qd, double *bias) { (void)q; (void)qd; (void)bias; abort(); }
void pin_gravity(const double *q, double *g) { (void)q; (void)g; abort(); }
void pin_coriolis_matrix(const double *q, const double *qd, double *c) { (void)q; (void)qd; (void)c; abort(); }
void pin_regressor(const double *q, const double *qd, const double *qdd, double *y) {
  (void)q; (void)qd; (void)qdd; (void)y; abort();
}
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
static void ours_bias(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qdd; OURS(bias)(q, qd, out);
}
#ifdef WITH_TERMS
static void ours_coriolis_matrix(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qdd; OURS(coriolis_matrix)(q, qd, out);
}
static void ours_regressor(const double *q, const double *qd, const double *qdd, double *out) {
  OURS(regressor)(q, qd, qdd, out);
}
static void ours_base_regressor(const double *q, const double *qd, const double *qdd, double *out) {
  OURS(base_regressor)(q, qd, qdd, out);
}
#else
#define ours_coriolis_matrix NULL
#define ours_regressor NULL
#define ours_base_regressor NULL
#endif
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
static void theirs_bias(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qdd; pin_bias(q, qd, out);
}
static void theirs_coriolis_matrix(const double *q, const double *qd, const double *qdd, double *out) {
  (void)qdd; pin_coriolis_matrix(q, qd, out);
}
static void theirs_regressor(const double *q, const double *qd, const double *qdd, double *out) {
  pin_regressor(q, qd, qdd, out);
}

/* Pinocchio's generated code (gen/bench_peer.py): CasADi's calling convention, outputs dense and
 * column-major as in Pinocchio's Data; peer_load sizes the work arrays of every function. */
#ifdef WITH_PEER
typedef long long int peer_int;
#define PEER_DECLARE(quantity)                                                                      \
  int peer_##quantity(const double **arg, double **res, peer_int *iw, double *w, int mem);          \
  int peer_##quantity##_work(peer_int *sz_arg, peer_int *sz_res, peer_int *sz_iw, peer_int *sz_w);
PEER_DECLARE(inverse_dynamics)
PEER_DECLARE(mass_matrix)
PEER_DECLARE(coriolis)
PEER_DECLARE(gravity)
PEER_DECLARE(bias)
PEER_DECLARE(coriolis_matrix)
PEER_DECLARE(regressor)
enum { PEER_MAX_ARGUMENTS = 8 };
static peer_int *peer_iw;
static double *peer_w;
static void peer_size(int (*work)(peer_int *, peer_int *, peer_int *, peer_int *), peer_int *iw, peer_int *w) {
  peer_int sz_arg, sz_res, sz_iw, sz_w;
  work(&sz_arg, &sz_res, &sz_iw, &sz_w);
  if (sz_arg > PEER_MAX_ARGUMENTS || sz_res > PEER_MAX_ARGUMENTS) abort();
  if (sz_iw > *iw) *iw = sz_iw;
  if (sz_w > *w) *w = sz_w;
}
static void peer_load(void) {
  peer_int iw = 1, w = 1;
  peer_size(peer_inverse_dynamics_work, &iw, &w);
  peer_size(peer_mass_matrix_work, &iw, &w);
  peer_size(peer_coriolis_work, &iw, &w);
  peer_size(peer_gravity_work, &iw, &w);
  peer_size(peer_bias_work, &iw, &w);
  peer_size(peer_coriolis_matrix_work, &iw, &w);
  peer_size(peer_regressor_work, &iw, &w);
  peer_iw = malloc(sizeof(peer_int) * (size_t)iw);
  peer_w = malloc(sizeof(double) * (size_t)w);
}
#define PEER_KERNEL(quantity)                                                                       \
  static void peer_kernel_##quantity(const double *q, const double *qd, const double *qdd, double *out) { \
    const double *arg[PEER_MAX_ARGUMENTS] = {q, qd, qdd};                                          \
    double *res[PEER_MAX_ARGUMENTS] = {out};                                                       \
    peer_##quantity(arg, res, peer_iw, peer_w, 0);                                                 \
  }
PEER_KERNEL(inverse_dynamics)
PEER_KERNEL(mass_matrix)
PEER_KERNEL(coriolis)
PEER_KERNEL(gravity)
PEER_KERNEL(bias)
PEER_KERNEL(coriolis_matrix)
PEER_KERNEL(regressor)
#define PEER(quantity) peer_kernel_##quantity
#else
static void peer_load(void) {}
#define PEER(quantity) NULL
#endif

enum { INVERSE_DYNAMICS, MASS_MATRIX, CORIOLIS, GRAVITY, BIAS, CORIOLIS_MATRIX, REGRESSOR, BASE_REGRESSOR, KERNELS };
static const char *const QUANTITIES[KERNELS] = {"inverse_dynamics", "mass_matrix", "coriolis", "gravity", "bias",
                                                "coriolis_matrix", "regressor", "base_regressor"};
static const kernel OURS_KERNELS[KERNELS] = {ours_inverse_dynamics, ours_mass_matrix, ours_coriolis, ours_gravity,
                                             ours_bias, ours_coriolis_matrix, ours_regressor, ours_base_regressor};
static const kernel THEIR_KERNELS[KERNELS] = {theirs_inverse_dynamics, theirs_mass_matrix, theirs_coriolis,
                                              theirs_gravity, theirs_bias, theirs_coriolis_matrix, theirs_regressor,
                                              NULL};
static const kernel PEER_KERNELS[KERNELS] = {PEER(inverse_dynamics), PEER(mass_matrix), PEER(coriolis), PEER(gravity),
                                             PEER(bias), PEER(coriolis_matrix), PEER(regressor), NULL};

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

static void read_parameters(const char *path, double *pi, double *beta) {
  FILE *file = fopen(path, "rb");
  size_t read = 0;
  if (file) {
    read = fread(pi, sizeof(double), ROBOT_NPARAMS_VALUE, file);
    read += ROBOT_NBASE_VALUE ? fread(beta, sizeof(double), ROBOT_NBASE_VALUE, file) : 0;
    fclose(file);
  }
  if (read != ROBOT_NPARAMS_VALUE + ROBOT_NBASE_VALUE) {
    fprintf(stderr, "%s: cannot read %d + %d parameters\n", path, ROBOT_NPARAMS_VALUE, ROBOT_NBASE_VALUE);
    exit(2);
  }
}

static int quantity_index(const char *name) {
  for (int k = 0; k < KERNELS; ++k)
    if (strcmp(name, QUANTITIES[k]) == 0) return k;
  fprintf(stderr, "unknown quantity %s\n", name);
  exit(2);
}

static void load(const char *model) {
  if (pin_load(model) != N) {
    fprintf(stderr, "%s: cannot load a %d-DOF Pinocchio model\n", model, N);
    exit(2);
  }
}

/* ours . pi (a row-major rows x columns matrix times a vector) */
static void times(const double *matrix, const double *vector, int rows, int columns, double *out) {
  for (int r = 0; r < rows; ++r) {
    out[r] = 0.0;
    for (int c = 0; c < columns; ++c) out[r] += matrix[r * columns + c] * vector[c];
  }
}

/* Max |ours - Pinocchio| / max(1, max |Pinocchio|) per quantity over all states: M its upper
 * triangle (all crba computes), C all of it (ours row-major, Pinocchio's column-major); the
 * regressors, whose parameters are Pinocchio's joint-frame ones on its side, as Y pi and
 * Yb beta against Pinocchio's rnea. Then, with the peer, the same of the peer's outputs, which
 * are laid out as Pinocchio's (column-major, the regressor of the same parameters). */
static int check(const char *model, const char *states_path, const char *parameters_path) {
  long count;
  int n;
  double *states = read_states(states_path, &count, &n);
  static double ours[OUTPUT_SIZE], theirs[OUTPUT_SIZE], product[N], pi[ROBOT_NPARAMS_VALUE],
      beta[ROBOT_NBASE_VALUE + 1];
  load(model);
  read_parameters(parameters_path, pi, beta);
  for (int side = 0; side < 2; ++side) {
    for (int k = 0; k < KERNELS; ++k) {
      double error = 0.0, scale = 1.0;
      const kernel mine = side == 0 ? OURS_KERNELS[k] : PEER_KERNELS[k];
      const int columns = k == REGRESSOR ? 10 * N : (k == MASS_MATRIX || k == CORIOLIS_MATRIX ? N : 1);
      if (!mine) continue;
      for (long s = 0; s < count; ++s) {
        const double *x = states + 3L * n * s;
        mine(x, x + n, x + 2 * n, ours);
        if (side == 0 && (k == REGRESSOR || k == BASE_REGRESSOR)) {
          THEIR_KERNELS[INVERSE_DYNAMICS](x, x + n, x + 2 * n, theirs);
          times(ours, k == REGRESSOR ? pi : beta, n, k == REGRESSOR ? ROBOT_NPARAMS_VALUE : ROBOT_NBASE_VALUE, product);
          memcpy(ours, product, sizeof product);
        } else {
          THEIR_KERNELS[k](x, x + n, x + 2 * n, theirs);
        }
        for (int r = 0; r < n; ++r) {
          const int matrix = side == 0 ? (k == MASS_MATRIX || k == CORIOLIS_MATRIX) : columns > 1;
          for (int c = (k == MASS_MATRIX ? r : 0); c < (matrix ? (side == 0 ? n : columns) : 1); ++c) {
            double a = matrix ? ours[side == 0 ? r * n + c : c * n + r] : ours[r], b = matrix ? theirs[c * n + r] : theirs[r];
            if (fabs(a - b) > error) error = fabs(a - b);
            if (fabs(b) > scale) scale = fabs(b);
          }
        }
      }
      printf("%s%s %.3e\n", side == 0 ? "" : "peer.", QUANTITIES[k], error / scale);
    }
  }
  return 0;
}

static double seconds(clockid_t clock) {
  struct timespec now;
  clock_gettime(clock, &now);
  return (double)now.tv_sec + 1e-9 * (double)now.tv_nsec;
}

int main(int argc, char **argv) {
  long count, calls;
  int n, k;
  static double out[OUTPUT_SIZE];
  double *states, checksum, wall, cpu;
  kernel chosen;
  peer_load();
  if (argc == 5 && strcmp(argv[1], "check") == 0) return check(argv[2], argv[3], argv[4]);
  if (argc != 7 || strcmp(argv[1], "time") != 0) {
    fprintf(stderr, "usage: %s time ours|pinocchio|peer QUANTITY MODEL.txt STATES.bin CALLS | check MODEL.txt STATES.bin "
                    "PARAMETERS.bin\n", argv[0]);
    return 2;
  }
  k = quantity_index(argv[3]);
  states = read_states(argv[5], &count, &n);
  calls = atol(argv[6]);
  chosen = strcmp(argv[2], "ours") == 0 ? OURS_KERNELS[k] : strcmp(argv[2], "peer") == 0 ? PEER_KERNELS[k] : THEIR_KERNELS[k];
  if (!chosen) {
    fprintf(stderr, "%s has no %s on this side\n", argv[2], argv[3]);
    return 2;
  }
  if (chosen == THEIR_KERNELS[k]) load(argv[4]);
  run_kernel(chosen, states, count, count < calls ? count : calls, n, out); /* warm-up */
  wall = seconds(CLOCK_MONOTONIC);
  cpu = seconds(CLOCK_THREAD_CPUTIME_ID);
  checksum = run_kernel(chosen, states, count, calls, n, out);
  cpu = seconds(CLOCK_THREAD_CPUTIME_ID) - cpu;
  wall = seconds(CLOCK_MONOTONIC) - wall;
  printf("%.3f %.3f %.17g\n", 1e9 * wall / (double)calls, 1e9 * cpu / (double)calls, checksum);
  return 0;
}
