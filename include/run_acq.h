/*
 * run_acq.h - the acquisition side of a run: driver -> ring, on a thread.
 *
 * run_acq reads the driver on a thread of its own straight into a
 * single-producer single-consumer ring (ring.h), and hands the frames to
 * the processing thread in stream order. A file waits for the consumer:
 * nothing is dropped. A live source (a device, or replay paced in real
 * time) cannot wait: what does not fit in the ring is dropped and counted
 * as an overrun, and a lost device (the driver returns -ENOTCONN while it
 * reconnects) likewise; both are gaps, published to the processing side
 * before the first frame after them. With a recording (rec.h), a second
 * ring carries the raw counts in step with the frames, and the counts of
 * exactly the frames the pipeline took are written to it (the recording
 * tap); it ends at a reconnection that changed the device's conversion.
 * A replayed file is hashed (SHA-256) on a third thread. It does not
 * detect, judge or store anything (run.h).
 *
 * Threads: run_acq_create/start/stop/destroy and every consumer call are
 * made from the processing thread; run_acq_get_live from any thread. The
 * acquisition and hash threads are started with signals blocked.
 */
#ifndef IMPACTD_RUN_ACQ_H
#define IMPACTD_RUN_ACQ_H

#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>

struct drv;
struct rec;
struct run_acq;

/* A discontinuity of the stream: frames pos - 1 and pos are not adjacent. */
struct run_acq_gap {
	uint64_t pos;
	const char *kind;		/* "device_lost" or "overrun" (static) */
	bool conversion_changed;	/* the device came back with another conversion */
};

/* The stream as it goes, for status. */
#define RUN_ACQ_WHY 512		/* bytes of a lost device's message (= LOG_ERROR_MAX) */

struct run_acq_live {
	bool device_lost;		/* the device is lost now, the driver reconnecting */
	bool device_incompatible;	/* and what answers does not fit the configuration */
	unsigned gaps;			/* discontinuities so far (a lost device, an overrun) */
	unsigned overruns;		/* times the ring was full and frames were dropped */
	uint64_t overrun_frames;	/* frames dropped */
	char why[RUN_ACQ_WHY];		/* while lost: the driver's last error, else "" */
};

struct run_acq_params {
	struct drv *drv;		/* opened, borrowed */
	size_t nch;			/* channels per frame */
	size_t ring_frames;		/* ring capacity [frames] */
	bool live;			/* never wait for the consumer: drop and count */
	struct rec *rec;		/* the session's recording, borrowed; NULL = none */
	int hash_fd;			/* hash this open file (borrowed, read with pread); -1 = none */
	const char *hash_path;		/* its name, for messages */
};

/* Build the rings. Returns 0 or -ENOMEM; *out untouched on error. */
int run_acq_create(struct run_acq **out, const struct run_acq_params *p);
/* Stops the threads still running; NULL is a no-op. */
void run_acq_destroy(struct run_acq *a);

/* Start the driver and the threads. Returns 0 or a negative errno. */
int run_acq_start(struct run_acq *a);
/* Ask the acquisition to stop (a blocked read returns), join both threads. */
void run_acq_stop(struct run_acq *a);

/*
 * Consumer: collect the gaps published so far, then point *frames at up
 * to max frames (interleaved, borrowed until run_acq_consume). Returns the
 * count (0: none yet), or -ENOMEM when the gap list cannot grow.
 */
long run_acq_peek(struct run_acq *a, const float **frames, size_t max);
/* Consumer: release n peeked frames of which the pipeline took fed (recorded). */
void run_acq_consume(struct run_acq *a, size_t n, size_t fed);
/* Has the acquisition ended and the ring been emptied? */
bool run_acq_drained(const struct run_acq *a);
/*
 * Processing thread: wait for frames (an empty ring), without polling: the
 * acquisition thread wakes it when it commits frames or ends. Returns after
 * 20 ms at most (a flag a signal handler set is seen then), or at
 * run_acq_wake.
 */
void run_acq_idle(struct run_acq *a);
/* Any thread: end the processing thread's run_acq_idle now (a request for it to serve). */
void run_acq_wake(struct run_acq *a);

/*
 * After run_acq_stop: the gap the stream ended in, if any, is collected.
 * Returns 0 when the stream ended cleanly (or was stopped), or the
 * driver's negative errno (it logged what went wrong).
 */
int run_acq_finish(struct run_acq *a);
/* Does a record of block frames from frame start hold a gap? */
bool run_acq_spans_gap(const struct run_acq *a, int64_t start, size_t block);
/*
 * Does frame start come after the device came back with another conversion
 * (drv.h)? From that frame on, the counts are not on the recording's scale:
 * the recording ends there and the run rejects the later hits.
 */
bool run_acq_conversion_changed(const struct run_acq *a, int64_t start);
/* The gaps collected, in stream order; *n: their count. Borrowed. */
const struct run_acq_gap *run_acq_get_gaps(const struct run_acq *a, size_t *n);
/*
 * The SHA-256 (hex) of the hashed file after run_acq_finish, or "" (the
 * reason logged: it could not be read, or it changed while the run read it).
 */
const char *run_acq_get_sha256(const struct run_acq *a);
/* Has the recording failed (the run goes on without it)? */
bool run_acq_record_failed(const struct run_acq *a);
/* The live counters; any thread. live: output. */
void run_acq_get_live(struct run_acq *a, struct run_acq_live *live);

#endif
