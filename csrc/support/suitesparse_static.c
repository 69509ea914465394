/* What a self-contained _sat.abi3.so needs besides Debian's static SuiteSparse, LAPACK and BLAS
 * (CMake option SAT_STATIC_SUITESPARSE; docs/blender-versions.md has the evidence).
 *
 * Debian builds those archives -fPIE, not -fPIC. Their references to their own globals link into a
 * shared object once -Wl,--exclude-libs,ALL makes those symbols local, but three kinds of reference
 * cannot be satisfied from a shared object and are provided here instead:
 *   - libcholmod.a (cholmod_error.o) and libcamd.a (camd_2.o) read libc's stdout and stderr
 *     PC-relative, which needs a copy relocation that only an executable has; -Wl,--wrap=stdout and
 *     -Wl,--wrap=stderr send those reads to the two pointers below, filled from libc at load time;
 *   - LAPACK's xerbla.f prints through libgfortran, whose static archive uses local-exec TLS, which a
 *     shared object cannot hold; SuiteSparse never passes BLAS/LAPACK an invalid argument, so the
 *     replacement records nothing and returns (the core never prints);
 *   - libcholmod.a is built with METIS and OpenMP, and Debian ships neither libmetis.a nor a
 *     PIC libgomp.a: METIS reports failure, after which CHOLMOD keeps its AMD ordering, and the one
 *     OpenMP region (supernodal numeric factorisation) runs as a team of one thread.
 */
#include <stddef.h>
#include <stdio.h>

#define SUPPORT_HIDDEN __attribute__((visibility("hidden")))

extern FILE *__real_stdout, *__real_stderr;
SUPPORT_HIDDEN FILE *__wrap_stdout, *__wrap_stderr;

__attribute__((constructor)) static void copy_standard_streams(void) {
  __wrap_stdout = __real_stdout;
  __wrap_stderr = __real_stderr;
}

SUPPORT_HIDDEN void xerbla_(const char *name, const int *info, size_t name_length);
SUPPORT_HIDDEN void xerbla_(const char *name, const int *info, size_t name_length) {
  (void)name;
  (void)info;
  (void)name_length;
}

/* METIS 5 signatures with idx_t = int32_t (Debian's build); METIS_ERROR is -4. */
SUPPORT_HIDDEN int METIS_NodeND(void *nvtxs, void *xadj, void *adjncy, void *vwgt, void *options,
                                void *perm, void *iperm);
SUPPORT_HIDDEN int METIS_NodeND(void *nvtxs, void *xadj, void *adjncy, void *vwgt, void *options,
                                void *perm, void *iperm) {
  (void)nvtxs, (void)xadj, (void)adjncy, (void)vwgt, (void)options, (void)perm, (void)iperm;
  return -4;
}
SUPPORT_HIDDEN int METIS_ComputeVertexSeparator(void *nvtxs, void *xadj, void *adjncy, void *vwgt,
                                                void *options, void *sepsize, void *part);
SUPPORT_HIDDEN int METIS_ComputeVertexSeparator(void *nvtxs, void *xadj, void *adjncy, void *vwgt,
                                                void *options, void *sepsize, void *part) {
  (void)nvtxs, (void)xadj, (void)adjncy, (void)vwgt, (void)options, (void)sepsize, (void)part;
  return -4;
}

/* libgomp's entry for `#pragma omp parallel`: a team of one runs the outlined body once. */
SUPPORT_HIDDEN void GOMP_parallel(void (*body)(void *), void *data, unsigned num_threads, unsigned flags);
SUPPORT_HIDDEN void GOMP_parallel(void (*body)(void *), void *data, unsigned num_threads, unsigned flags) {
  (void)num_threads;
  (void)flags;
  body(data);
}
SUPPORT_HIDDEN int omp_get_num_threads(void);
SUPPORT_HIDDEN int omp_get_num_threads(void) { return 1; }
SUPPORT_HIDDEN int omp_get_thread_num(void);
SUPPORT_HIDDEN int omp_get_thread_num(void) { return 0; }
