/*
 * syncer.h - the daemon's push of its stored runs to the workshop's
 * central store ([sync] url), on a thread of its own.
 *
 * After each stored session the daemon kicks it; it then runs impactctl
 * sync (beside impactd, or in ../bin), which pushes what the central store
 * lacks, every run whole or not at all: libpq stays out of the daemon, and
 * a failing server cannot take it down. When the server
 * cannot be reached it tries again after 1 s, doubling to at most 30 s,
 * says so once per outage and again when it is back. A session never
 * waits for it, and the local store stays complete whatever happens
 * upstream: nothing is ever taken out of it.
 *
 * Invariant: one push at a time, on the syncer's thread only.
 * Threads: create, kick and destroy from the daemon's thread.
 */
#ifndef IMPACTD_SYNCER_H
#define IMPACTD_SYNCER_H

struct syncer;

/*
 * Start pushing db (a SQLite store; copied) to url, the runs without a
 * stand named stand (copied); a first push right away. Returns 0, or a
 * negative errno (logged: no impactctl to run; the thread could not start).
 */
int syncer_create(struct syncer **out, const char *db, const char *url, const char *stand);
/* A run was stored: push now (during an outage too: a try out of turn). */
void syncer_kick(struct syncer *s);
/* Stop (a push under way is cut: what it had committed stays) and free. NULL is a no-op. */
void syncer_destroy(struct syncer *s);

#endif
