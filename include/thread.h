/*
 * thread.h - worker threads that never take a signal.
 *
 * Signals reach the process's main thread only (its loop reads the flags
 * the handlers set): every worker is started with all signals blocked, so
 * a handler never interrupts an acquisition, a hash or a session. It does
 * nothing else.
 */
#ifndef IMPACTD_THREAD_H
#define IMPACTD_THREAD_H

#include <pthread.h>

/*
 * pthread_create with every signal blocked in the new thread; the
 * caller's mask is unchanged. Returns 0 or a negative errno. Any thread.
 */
int thread_start(pthread_t *t, void *(*fn)(void *), void *arg);

#endif
