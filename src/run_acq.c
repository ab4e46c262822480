/*
 * run_acq.c - the acquisition side of a run (see run_acq.h).
 */
#include "run_acq.h"
#include "vec.h"
#include "drv.h"
#include "hash.h"
#include "log.h"
#include "rec.h"
#include "ring.h"
#include "thread.h"

#include <errno.h>
#include <stdio.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <time.h>

#define ACQ_CHUNK 4096			/* frames per driver read */
#define ACQ_WAIT_MS 20			/* a wait's longest: flags a signal handler set are seen */
#define ACQ_WAKE_FRAMES (8 * ACQ_CHUNK)	/* a file's frames gathered before the processing wakes */
#define ACQ_GAPQ 256			/* gaps published and not yet collected, at most */

static const char gap_device_lost[] = "device_lost", gap_overrun[] = "overrun";

/*
 * One side waits for a condition the other side makes true (frames in the
 * ring, room in it) and wakes it. The waiter tests the condition under the
 * mutex and waits on it; the other side changes the ring, then signals
 * under the mutex: a change made before the test is seen by it, one made
 * after reaches the wait (no lost wake-up). A wait also ends after
 * ACQ_WAIT_MS. The mutex is taken once per committed chunk, uncontended.
 */
struct waiter {
	pthread_mutex_t mu;
	pthread_cond_t cv;
};

struct run_acq {
	struct run_acq_params p;
	struct ring *ring;
	struct ring *cring;		/* with rec: the frames' raw counts (int32 in float slots) */
	float *scratch;			/* [ACQ_CHUNK * nch] frames read while the ring is full */
	bool rec_failed;

	/* acquisition thread -> processing thread: gaps before the frames after them */
	struct run_acq_gap gapq[ACQ_GAPQ];
	atomic_uint gaps_pub, gaps_got;	/* published, collected */
	atomic_uint gaps_begun;		/* gaps so far, the one going on included */
	const char *gap_pending;	/* acquisition side: kind of a gap not published yet */
	bool conv_pending;		/* acquisition side: it changed the conversion */
	unsigned conv_seen;		/* acquisition side: the driver's conversion changes seen */
	uint64_t acq_frames;		/* acquisition side: frames committed */
	atomic_bool lost;		/* the device is lost now */
	pthread_mutex_t why_mu;
	char why[RUN_ACQ_WHY];		/* while lost: the driver's last error (under why_mu) */
	atomic_uint overruns;
	atomic_uint_fast64_t overrun_frames;
	struct run_acq_gap *gaps;	/* processing side: collected, in stream order */
	size_t ngaps, cap_gaps;
	int64_t conv_at;		/* processing side: the first frame on another conversion, or -1 */
	uint64_t taken;			/* processing side: frames consumed */

	struct waiter data;		/* the processing thread waits for frames */
	struct waiter room;		/* the acquisition thread waits for room (a file only) */
	bool waiters;			/* initialised */

	pthread_t acq_thread, hash_thread;
	bool acq_started, hash_started;
	atomic_int done;		/* the acquisition thread has finished */
	atomic_int status;		/* 0 end of data, <0 error */
	atomic_int quit;		/* ask the acquisition thread to stop */
	int hash_rc;
	char sha256[65];
	struct stat hashed;		/* the file as the run began to read it */
};

static int waiter_init(struct waiter *w)
{
	pthread_condattr_t at;
	int rc;

	if ((rc = pthread_mutex_init(&w->mu, NULL)) != 0)
		return -rc;
	if ((rc = pthread_condattr_init(&at)) != 0 ||
	    (rc = pthread_condattr_setclock(&at, CLOCK_MONOTONIC)) != 0 ||
	    (rc = pthread_cond_init(&w->cv, &at)) != 0) {
		pthread_mutex_destroy(&w->mu);
		return -rc;
	}
	pthread_condattr_destroy(&at);
	return 0;
}

static void waiter_destroy(struct waiter *w)
{
	pthread_cond_destroy(&w->cv);
	pthread_mutex_destroy(&w->mu);
}

/* Wait until ready(a), a wake-up or ACQ_WAIT_MS. */
static void waiter_wait(struct waiter *w, bool (*ready)(const struct run_acq *), const struct run_acq *a)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	t.tv_nsec += ACQ_WAIT_MS * 1000000L;
	if (t.tv_nsec >= 1000000000L) {
		t.tv_sec++;
		t.tv_nsec -= 1000000000L;
	}
	pthread_mutex_lock(&w->mu);
	if (!ready(a))
		pthread_cond_timedwait(&w->cv, &w->mu, &t);
	pthread_mutex_unlock(&w->mu);
}

/* After changing what w's side waits for: wake it, if it waits. */
static void waiter_wake(struct waiter *w)
{
	pthread_mutex_lock(&w->mu);
	pthread_cond_signal(&w->cv);
	pthread_mutex_unlock(&w->mu);
}

/* Frames worth waking the processing for: live, any; from a file, a batch (half the ring at most). */
static size_t wake_frames(const struct run_acq *a)
{
	size_t half = ring_get_capacity(a->ring) / 2;

	return a->p.live ? 1 : ACQ_WAKE_FRAMES < half ? ACQ_WAKE_FRAMES : half;
}

static bool has_frames(const struct run_acq *a)
{
	return ring_get_fill(a->ring) >= wake_frames(a) || atomic_load(&a->done);
}

static bool has_room(const struct run_acq *a)
{
	return ring_get_fill(a->ring) < ring_get_capacity(a->ring) || atomic_load(&a->quit);
}

int run_acq_create(struct run_acq **out, const struct run_acq_params *p)
{
	struct run_acq *a = calloc(1, sizeof(*a));

	if (a == NULL)
		return -ENOMEM;
	a->p = *p;
	a->hash_rc = -ENOTSUP;
	a->conv_at = -1;
	atomic_init(&a->done, 0);
	atomic_init(&a->status, 0);
	atomic_init(&a->quit, 0);
	pthread_mutex_init(&a->why_mu, NULL);
	if (waiter_init(&a->data) < 0 || (waiter_init(&a->room) < 0 && (waiter_destroy(&a->data), 1))) {
		free(a);
		return -ENOMEM;
	}
	a->waiters = true;
	if (ring_create(&a->ring, p->nch, p->ring_frames) < 0 ||
	    (p->rec && ring_create(&a->cring, p->nch, ring_get_capacity(a->ring)) < 0) ||
	    (a->scratch = malloc(sizeof(float) * ACQ_CHUNK * p->nch)) == NULL) {
		run_acq_destroy(a);
		return -ENOMEM;
	}
	*out = a;
	return 0;
}

void run_acq_destroy(struct run_acq *a)
{
	if (a == NULL)
		return;
	run_acq_stop(a);
	ring_destroy(a->ring);
	ring_destroy(a->cring);
	free(a->scratch);
	free(a->gaps);
	if (a->waiters) {
		waiter_destroy(&a->data);
		waiter_destroy(&a->room);
	}
	pthread_mutex_destroy(&a->why_mu);
	free(a);
}

/* ---- the acquisition thread ---------------------------------------------- */

/* Publish the pending gap, unless the queue is full. */
static bool publish_gap(struct run_acq *a)
{
	unsigned pub = atomic_load_explicit(&a->gaps_pub, memory_order_relaxed);

	if (pub - atomic_load_explicit(&a->gaps_got, memory_order_acquire) >= ACQ_GAPQ)
		return false;
	a->gapq[pub % ACQ_GAPQ] = (struct run_acq_gap){ .pos = a->acq_frames, .kind = a->gap_pending,
						       .conversion_changed = a->conv_pending };
	atomic_store_explicit(&a->gaps_pub, pub + 1, memory_order_release);
	a->gap_pending = NULL;
	a->conv_pending = false;
	return true;
}

/* A gap begins (unless one is pending): counted now, published before the next frames. */
static void begin_gap(struct run_acq *a, const char *kind)
{
	if (a->gap_pending)
		return;
	a->gap_pending = kind;
	atomic_fetch_add(&a->gaps_begun, 1);
	if (kind == gap_overrun)
		atomic_fetch_add(&a->overruns, 1);
}

static void *acq_main(void *arg)
{
	struct run_acq *a = arg;
	size_t nch = a->p.nch;
	int status = 0;

	/* the driver writes straight into the ring: no copy on the way */
	while (!atomic_load(&a->quit)) {
		float *room, *croom = NULL;
		size_t n = ring_reserve(a->ring, &room, ACQ_CHUNK);
		bool full;
		ssize_t got;

		if (a->cring)	/* the counts ring moves in lockstep: the same room */
			n = ring_reserve(a->cring, &croom, n);
		full = n == 0;
		if (full && !a->p.live) {	/* a file waits for the consumer */
			waiter_wait(&a->room, has_room, a);
			continue;
		}
		got = drv_read(a->p.drv, full ? a->scratch : room, full ? ACQ_CHUNK : n);
		if (got == -ENOTCONN) {		/* the driver reconnects; we keep asking */
			if (!atomic_load(&a->lost))
				begin_gap(a, gap_device_lost);
			if (log_last_error()[0]) {	/* what the driver said, for the clients */
				pthread_mutex_lock(&a->why_mu);
				snprintf(a->why, sizeof(a->why), "%s", log_last_error());
				pthread_mutex_unlock(&a->why_mu);
				log_clear_error();
			}
			atomic_store(&a->lost, true);
			continue;
		}
		if (got == -ENODATA)
			break;
		if (got < 0) {
			if (!atomic_load(&a->quit))	/* else: stop cancelled the read */
				status = (int)got;
			break;
		}
		if (got == 0)
			continue;
		if (atomic_load(&a->lost)) {
			pthread_mutex_lock(&a->why_mu);
			a->why[0] = '\0';
			pthread_mutex_unlock(&a->why_mu);
		}
		atomic_store(&a->lost, false);
		if (drv_get_conversion_changes(a->p.drv) != a->conv_seen) {	/* after a reconnection */
			a->conv_seen = drv_get_conversion_changes(a->p.drv);
			a->conv_pending = true;
			if (!a->gap_pending)
				begin_gap(a, gap_device_lost);
		}
		if (full || (a->gap_pending && !publish_gap(a))) {
			begin_gap(a, gap_overrun);
			atomic_fetch_add(&a->overrun_frames, (uint_fast64_t)got);
			continue;
		}
		if (a->cring) {	/* committed first: the consumer sees its counts with the frames */
			memcpy(croom, drv_get_raw(a->p.drv), sizeof(int32_t) * nch * (size_t)got);
			ring_commit(a->cring, (size_t)got);
		}
		ring_commit(a->ring, (size_t)got);
		a->acq_frames += (uint64_t)got;
		/* live: at once; a file: once a batch has gathered (no wake-up per chunk) */
		if (ring_get_fill(a->ring) >= wake_frames(a))
			waiter_wake(&a->data);
	}
	atomic_store(&a->status, status);
	atomic_store(&a->done, 1);
	waiter_wake(&a->data);
	return NULL;
}

static void *hash_main(void *arg)
{
	struct run_acq *a = arg;

	/*
	 * At normal priority: on a busy machine a hash left for idle moments
	 * would be what the run waits for at its end (run_acq_stop joins it).
	 */
	a->hash_rc = hash_fd_sha256(a->p.hash_fd, a->sha256);
	return NULL;
}

int run_acq_start(struct run_acq *a)
{
	int rc;

	if ((rc = drv_start(a->p.drv)) < 0)
		return rc;
	if ((rc = thread_start(&a->acq_thread, acq_main, a)) < 0)
		return rc;
	a->acq_started = true;
	if (a->p.hash_fd >= 0 && fstat(a->p.hash_fd, &a->hashed) == 0 &&
	    thread_start(&a->hash_thread, hash_main, a) == 0)
		a->hash_started = true;
	return 0;
}

void run_acq_stop(struct run_acq *a)
{
	if (a->acq_started) {
		atomic_store(&a->quit, 1);
		waiter_wake(&a->room);
		drv_stop(a->p.drv);	/* a blocked read returns now */
		pthread_join(a->acq_thread, NULL);
		a->acq_started = false;
	}
	if (a->hash_started) {
		pthread_join(a->hash_thread, NULL);
		a->hash_started = false;
	}
}

/* ---- the processing side ------------------------------------------------- */

/* Take the gaps published so far (before the frames after them). */
static int collect_gaps(struct run_acq *a)
{
	unsigned pub = atomic_load_explicit(&a->gaps_pub, memory_order_acquire);
	unsigned got = atomic_load_explicit(&a->gaps_got, memory_order_relaxed);

	for (; got != pub; got++) {
		/* rare: a gap is an event */
		if (vec_grow(&a->gaps, &a->cap_gaps, a->ngaps, sizeof(*a->gaps), 64) < 0)
			return -ENOMEM;
		a->gaps[a->ngaps++] = a->gapq[got % ACQ_GAPQ];
		log_warn("stream gap before frame %llu (%s)",
			 (unsigned long long)a->gaps[a->ngaps - 1].pos, a->gaps[a->ngaps - 1].kind);
		if (a->gaps[a->ngaps - 1].conversion_changed && a->conv_at < 0) {
			a->conv_at = (int64_t)a->gaps[a->ngaps - 1].pos;
			log_warn("the device's conversion changed at frame %lld: %sthe hits after it "
				 "are rejected (conversion_changed)", (long long)a->conv_at,
				 a->p.rec ? "the recording ends there, and " : "");
		}
		atomic_store_explicit(&a->gaps_got, got + 1, memory_order_release);
	}
	return 0;
}

long run_acq_peek(struct run_acq *a, const float **frames, size_t max)
{
	size_t n = ring_peek(a->ring, frames, max);
	int rc = collect_gaps(a);	/* after the peek: they come before its frames */

	return rc < 0 ? rc : (long)n;
}

/* Record the counts of the fed frames; a failed recording ends there, the run goes on. */
static void record(struct run_acq *a, const float *counts, size_t n)
{
	for (size_t off = 0; off < n && !a->rec_failed; off += REC_MAX_FRAMES) {
		size_t m = n - off < REC_MAX_FRAMES ? n - off : REC_MAX_FRAMES;

		if (rec_write(a->p.rec, (const int32_t *)(const void *)(counts + off * a->p.nch), m) < 0) {
			log_err("the session's recording stopped: the run goes on without it");
			a->rec_failed = true;
		}
	}
}

void run_acq_consume(struct run_acq *a, size_t n, size_t fed)
{
	if (a->cring) {		/* exactly the frames the pipeline took, on one conversion */
		const float *c;
		size_t keep = fed;

		if (a->conv_at >= 0) {	/* up to the frame the conversion changed at */
			int64_t left = a->conv_at - (int64_t)a->taken;

			keep = left <= 0 ? 0 : (uint64_t)left < fed ? (size_t)left : fed;
		}
		ring_peek(a->cring, &c, n);
		record(a, c, keep);
		ring_consume(a->cring, n);
	}
	ring_consume(a->ring, n);
	a->taken += n;
	if (!a->p.live)
		waiter_wake(&a->room);	/* a file's reader may wait for room */
}

bool run_acq_drained(const struct run_acq *a)
{
	return atomic_load(&a->done) && ring_get_fill(a->ring) == 0;
}

void run_acq_idle(struct run_acq *a)
{
	waiter_wait(&a->data, has_frames, a);
}

void run_acq_wake(struct run_acq *a)
{
	waiter_wake(&a->data);
}

int run_acq_finish(struct run_acq *a)
{
	if (a->gap_pending && publish_gap(a))	/* the stream ended in a gap: a lost device */
		collect_gaps(a);
	if (a->hash_rc == 0) {	/* written to while it was read: neither hash is of what was analysed */
		struct stat now;

		if (fstat(a->p.hash_fd, &now) != 0 || now.st_size != a->hashed.st_size ||
		    now.st_mtim.tv_sec != a->hashed.st_mtim.tv_sec ||
		    now.st_mtim.tv_nsec != a->hashed.st_mtim.tv_nsec) {
			log_warn("%s: the file changed while it was read: no hash is stored",
				 a->p.hash_path);
			a->hash_rc = -ESTALE;
		}
	}
	if (a->hash_rc < 0 && a->hash_rc != -ENOTSUP && a->hash_rc != -ESTALE)
		log_warn("%s: cannot hash the source file: %s", a->p.hash_path, strerror(-a->hash_rc));
	return atomic_load(&a->status);
}

bool run_acq_spans_gap(const struct run_acq *a, int64_t start, size_t block)
{
	for (size_t i = a->ngaps; i-- > 0;) {
		int64_t pos = (int64_t)a->gaps[i].pos;

		if (pos <= start)
			return false;
		if (pos < start + (int64_t)block)
			return true;
	}
	return false;
}

bool run_acq_conversion_changed(const struct run_acq *a, int64_t start)
{
	return a->conv_at >= 0 && start >= a->conv_at;
}

const struct run_acq_gap *run_acq_get_gaps(const struct run_acq *a, size_t *n)
{
	*n = a->ngaps;
	return a->gaps;
}

const char *run_acq_get_sha256(const struct run_acq *a)
{
	return a->hash_rc == 0 ? a->sha256 : "";
}

bool run_acq_record_failed(const struct run_acq *a)
{
	return a->rec_failed;
}

void run_acq_get_live(struct run_acq *a, struct run_acq_live *live)
{
	live->device_lost = atomic_load(&a->lost);
	live->device_incompatible = live->device_lost && drv_is_incompatible(a->p.drv);
	live->gaps = atomic_load(&a->gaps_begun);
	live->overruns = atomic_load(&a->overruns);
	live->overrun_frames = atomic_load(&a->overrun_frames);
	pthread_mutex_lock(&a->why_mu);
	snprintf(live->why, sizeof(live->why), "%s", live->device_lost ? a->why : "");
	pthread_mutex_unlock(&a->why_mu);
}
