/*
 * threads.c — the worker threads: how many to use, and sat_parallel_for, which splits a loop into
 * contiguous chunks over at most 64 pthreads (the first chunk on the calling thread) and joins them
 * before returning; sat_parallel_for_interleaved deals the loop out in blocks instead. A thread that
 * cannot be started costs speed, never the result.
 */
#define _POSIX_C_SOURCE 200809L
#include "sat_internal.h"

#include <pthread.h>
#include <unistd.h>

int sat_thread_count(int requested) {
  long n = requested;
  if (n <= 0) {
    n = sysconf(_SC_NPROCESSORS_ONLN);
    if (n <= 0) n = 1;
  }
  if (n > 64) n = 64;
  return (int)n;
}

/* One thread's share of a loop: the contiguous range [begin, end) when block is 0
 * (sat_parallel_for), else the blocks first, first + stride, ... of `block` items each
 * (sat_parallel_for_interleaved). */
typedef struct parallel_job {
  sat_parallel_fn fn;
  void *user;
  size_t begin, end;
  size_t count, block, first, stride;
  int thread;
} parallel_job;

static void run_job(const parallel_job *job) {
  if (job->block == 0) {
    job->fn(job->user, job->begin, job->end, job->thread);
    return;
  }
  for (size_t b = job->first; b * job->block < job->count; b += job->stride) {
    const size_t begin = b * job->block;
    const size_t end = job->count - begin < job->block ? job->count : begin + job->block;
    job->fn(job->user, begin, end, job->thread);
  }
}

static void *job_entry(void *arg) {
  run_job(arg);
  return NULL;
}

/* Runs jobs[1 .. threads - 1] on their own pthreads and jobs[0] on the calling thread, then joins
 * them; a job whose thread cannot be started runs on the calling thread after the others. Returns 1
 * when a thread could not be started, else 0. */
static int run_jobs(const parallel_job *jobs, int threads) {
  pthread_t tid[64];
  int started[64] = {0};
  int failed = 0;
  for (int t = 1; t < threads; t++) {
    if (pthread_create(&tid[t], NULL, job_entry, (void *)&jobs[t]) == 0) {
      started[t] = 1;
    } else {
      failed = 1;
    }
  }
  run_job(&jobs[0]);
  for (int t = 1; t < threads; t++) {
    if (started[t]) {
      pthread_join(tid[t], NULL);
    } else {
      run_job(&jobs[t]);
    }
  }
  return failed;
}

int sat_parallel_for(size_t count, int threads, sat_parallel_fn fn, void *user) {
  if (threads < 1) threads = 1;
  if ((size_t)threads > count) threads = count > 0 ? (int)count : 1;
  if (threads == 1) {
    fn(user, 0, count, 0);
    return 0;
  }
  parallel_job jobs[64] = {{0}};
  for (int t = 0; t < threads; t++) {
    jobs[t].fn = fn;
    jobs[t].user = user;
    jobs[t].begin = count * (size_t)t / (size_t)threads;
    jobs[t].end = count * (size_t)(t + 1) / (size_t)threads;
    jobs[t].thread = t;
  }
  return run_jobs(jobs, threads);
}

int sat_parallel_for_interleaved(size_t count, size_t block, int threads, sat_parallel_fn fn, void *user) {
  if (block < 1) block = 1;
  const size_t blocks = count / block + (count % block != 0);
  if (threads < 1) threads = 1;
  if ((size_t)threads > blocks) threads = blocks > 0 ? (int)blocks : 1;
  if (threads == 1) {
    fn(user, 0, count, 0);
    return 0;
  }
  parallel_job jobs[64] = {{0}};
  for (int t = 0; t < threads; t++) {
    jobs[t].fn = fn;
    jobs[t].user = user;
    jobs[t].count = count;
    jobs[t].block = block;
    jobs[t].first = (size_t)t;
    jobs[t].stride = (size_t)threads;
    jobs[t].thread = t;
  }
  return run_jobs(jobs, threads);
}
