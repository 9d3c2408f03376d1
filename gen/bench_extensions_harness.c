/* C side of `python -m gen.bench_extensions`: times one kernel, ours (the generated forward
 * dynamics, derivatives and kinematics of robot ROBOT) or Pinocchio's
 * (gen/bench_pinocchio_extensions.cpp), over pre-generated random states, or checks that the two
 * agree. One binary holds both sides.
 *
 * Build: cc -DROBOT=panda -DROBOT_HEADER='"panda_dynamics.h"' -DROBOT_NDOF_VALUE=7 ..., linked with
 * the generated folder's sources and Pinocchio's object.
 * Usage: bench time ours|pinocchio QUANTITY MODEL.txt STATES.bin CALLS -> "ns_per_call checksum"
 *        bench check MODEL.txt STATES.bin                            -> "QUANTITY max_rel_error" lines
 * STATES.bin: int32 count, int32 ndof, then count x (q, qd, x) doubles, x the third input (qdd of
 * the inverse dynamics' derivatives, tau of the forward dynamics). */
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
#define N ROBOT_NDOF_VALUE
#define OUTPUT_SIZE (N + 3 * N * N + 16 + 6 * N)

int pinx_load(const char *path);
void pinx_forward_dynamics(const double *q, const double *qd, const double *tau, double *qdd);
void pinx_mass_matrix_inverse(const double *q, double *minv);
void pinx_inverse_dynamics_derivatives(const double *q, const double *qd, const double *qdd, double *out);
void pinx_forward_dynamics_derivatives(const double *q, const double *qd, const double *tau, double *out);
void pinx_tool_jacobian(const double *q, double *out);
void pinx_frame_jacobian(const double *q, double *out);
void pinx_tool_jacobian_dot_qd(const double *q, const double *qd, double *out);

typedef void (*kernel)(const double *q, const double *qd, const double *x, double *out);

static void ours_forward_dynamics(const double *q, const double *qd, const double *x, double *out) {
  OURS(forward_dynamics)(q, qd, x, out);
}
static void ours_mass_matrix_inverse(const double *q, const double *qd, const double *x, double *out) {
  (void)qd; (void)x; OURS(mass_matrix_inverse)(q, out);
}
static void ours_inverse_dynamics_derivatives(const double *q, const double *qd, const double *x, double *out) {
  OURS(inverse_dynamics_derivatives)(q, qd, x, out, out + N, out + N + N * N);
}
static void ours_forward_dynamics_derivatives(const double *q, const double *qd, const double *x, double *out) {
  OURS(forward_dynamics_derivatives)(q, qd, x, out, out + N, out + N + N * N, out + N + 2 * N * N);
}
static void ours_tool_jacobian(const double *q, const double *qd, const double *x, double *out) {
  (void)qd; (void)x; OURS(tool_jacobian)(q, out, out + 16);
}
static void ours_tool_jacobian_dot_qd(const double *q, const double *qd, const double *x, double *out) {
  (void)x; OURS(tool_jacobian_dot_qd)(q, qd, out);
}
static void theirs_forward_dynamics(const double *q, const double *qd, const double *x, double *out) {
  pinx_forward_dynamics(q, qd, x, out);
}
static void theirs_mass_matrix_inverse(const double *q, const double *qd, const double *x, double *out) {
  (void)qd; (void)x; pinx_mass_matrix_inverse(q, out);
}
static void theirs_inverse_dynamics_derivatives(const double *q, const double *qd, const double *x, double *out) {
  pinx_inverse_dynamics_derivatives(q, qd, x, out);
}
static void theirs_forward_dynamics_derivatives(const double *q, const double *qd, const double *x, double *out) {
  pinx_forward_dynamics_derivatives(q, qd, x, out);
}
static void theirs_tool_jacobian(const double *q, const double *qd, const double *x, double *out) {
  (void)qd; (void)x; pinx_tool_jacobian(q, out);
}
static void theirs_frame_jacobian(const double *q, const double *qd, const double *x, double *out) {
  (void)qd; (void)x; pinx_frame_jacobian(q, out);
}
static void theirs_tool_jacobian_dot_qd(const double *q, const double *qd, const double *x, double *out) {
  (void)x; pinx_tool_jacobian_dot_qd(q, qd, out);
}

enum { FORWARD_DYNAMICS, MASS_MATRIX_INVERSE, INVERSE_DYNAMICS_DERIVATIVES, FORWARD_DYNAMICS_DERIVATIVES,
       TOOL_JACOBIAN, FRAME_JACOBIAN, TOOL_JACOBIAN_DOT_QD, KERNELS };
static const char *const QUANTITIES[KERNELS] = {
    "forward_dynamics", "mass_matrix_inverse", "inverse_dynamics_derivatives", "forward_dynamics_derivatives",
    "tool_jacobian", "frame_jacobian", "tool_jacobian_dot_qd"};
/* frame_jacobian: ours is tool_jacobian, Pinocchio's computeFrameJacobian alone */
static const kernel OURS_KERNELS[KERNELS] = {
    ours_forward_dynamics, ours_mass_matrix_inverse, ours_inverse_dynamics_derivatives,
    ours_forward_dynamics_derivatives, ours_tool_jacobian, ours_tool_jacobian, ours_tool_jacobian_dot_qd};
static const kernel THEIR_KERNELS[KERNELS] = {
    theirs_forward_dynamics, theirs_mass_matrix_inverse, theirs_inverse_dynamics_derivatives,
    theirs_forward_dynamics_derivatives, theirs_tool_jacobian, theirs_frame_jacobian, theirs_tool_jacobian_dot_qd};
/* The outputs of each kernel, in order: rows and columns (ours row-major, Pinocchio's column-major;
 * upper: only the upper triangle is compared, all computeMinverse fills). */
typedef struct { int rows, columns, upper; } Block;
static const Block BLOCKS[KERNELS][4] = {
    {{N, 1, 0}}, {{N, N, 1}}, {{N, 1, 0}, {N, N, 0}, {N, N, 0}}, {{N, 1, 0}, {N, N, 0}, {N, N, 0}, {N, N, 0}},
    {{4, 4, 0}, {6, N, 0}}, {{0, 0, 0}}, {{6, 1, 0}}};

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
  if (*n != N || fread(states, sizeof(double) * 3 * (size_t)*n, (size_t)*count, file) != (size_t)*count) {
    fprintf(stderr, "%s: truncated, or not %d-DOF states\n", path, N);
    exit(2);
  }
  fclose(file);
  return states;
}

static int quantity_index(const char *name) {
  for (int k = 0; k < KERNELS; ++k)
    if (strcmp(name, QUANTITIES[k]) == 0) return k;
  fprintf(stderr, "unknown quantity %s\n", name);
  exit(2);
}

static void load(const char *model) {
  if (pinx_load(model) != N) {
    fprintf(stderr, "%s: cannot load a %d-DOF Pinocchio model\n", model, N);
    exit(2);
  }
}

/* Max |ours - Pinocchio| / max(1, max |Pinocchio|) per quantity over all states. */
static int check(const char *model, const char *states_path) {
  long count;
  int n;
  double *states = read_states(states_path, &count, &n);
  static double ours[OUTPUT_SIZE], theirs[OUTPUT_SIZE];
  load(model);
  for (int k = 0; k < KERNELS; ++k) {
    double error = 0.0, scale = 1.0;
    if (BLOCKS[k][0].rows == 0) continue;
    for (long s = 0; s < count; ++s) {
      const double *x = states + 3L * n * s;
      int offset = 0;
      OURS_KERNELS[k](x, x + n, x + 2 * n, ours);
      THEIR_KERNELS[k](x, x + n, x + 2 * n, theirs);
      for (int b = 0; b < 4 && BLOCKS[k][b].rows; ++b) {
        const Block block = BLOCKS[k][b];
        for (int r = 0; r < block.rows; ++r) {
          for (int c = block.upper ? r : 0; c < block.columns; ++c) {
            double a = ours[offset + r * block.columns + c], t = theirs[offset + c * block.rows + r];
            if (fabs(a - t) > error) error = fabs(a - t);
            if (fabs(t) > scale) scale = fabs(t);
          }
        }
        offset += block.rows * block.columns;
      }
    }
    printf("%s %.3e\n", QUANTITIES[k], error / scale);
  }
  free(states);
  return 0;
}

int main(int argc, char **argv) {
  long count, calls;
  int n, k;
  static double out[OUTPUT_SIZE];
  double *states, checksum;
  struct timespec start, stop;
  kernel chosen;
  if (argc == 4 && strcmp(argv[1], "check") == 0) return check(argv[2], argv[3]);
  if (argc != 7 || strcmp(argv[1], "time") != 0) {
    fprintf(stderr, "usage: %s time ours|pinocchio QUANTITY MODEL.txt STATES.bin CALLS | check MODEL.txt STATES.bin\n",
            argv[0]);
    return 2;
  }
  k = quantity_index(argv[3]);
  states = read_states(argv[5], &count, &n);
  calls = atol(argv[6]);
  chosen = strcmp(argv[2], "ours") == 0 ? OURS_KERNELS[k] : THEIR_KERNELS[k];
  if (chosen == THEIR_KERNELS[k]) load(argv[4]);
  run_kernel(chosen, states, count, count < calls ? count : calls, n, out); /* warm-up */
  clock_gettime(CLOCK_MONOTONIC, &start);
  checksum = run_kernel(chosen, states, count, calls, n, out);
  clock_gettime(CLOCK_MONOTONIC, &stop);
  printf("%.3f %.17g\n", ((stop.tv_sec - start.tv_sec) * 1e9 + (stop.tv_nsec - start.tv_nsec)) / (double)calls, checksum);
  free(states);
  return 0;
}
