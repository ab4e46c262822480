/*
 * batch.c - recordings replayed, one run per file, several at a time (see
 * batch.h).
 *
 *   batch_replay   workers take the next file in order: run_create,
 *                  run_execute, then run_store on the shared store under
 *                  store_lock (the store opened by the first to need it);
 *                  the caller's thread draws the progress meanwhile, then
 *                  prints the summary or the rows.
 */
#include "batch.h"
#include "cfg.h"
#include "log.h"
#include "progress.h"
#include "report.h"
#include "run.h"
#include "store.h"
#include "thread.h"
#include "vec.h"

#include <dirent.h>
#include <errno.h>
#include <fftw3.h>
#include <pthread.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>
#include <time.h>

/* One file's run. */
struct job {
	const char *file;
	int rc;				/* 0 stored, 1 not begun, < 0 failed */
	struct run *run;		/* while it runs, for the progress (under mu) */
	struct run_result res;
};

struct batch {
	const struct cfg *cfg;
	const struct batch_opts *o;
	struct job *job;		/* [o->nfiles] */
	size_t next, finished;		/* under mu */
	int running;			/* workers not yet done, under mu */
	pthread_mutex_t mu;
	pthread_cond_t cv;		/* a worker is done */
	pthread_mutex_t store_lock;	/* st, and every transaction on it */
	struct store *st;
	int store_rc;			/* the store's open failed: every run fails */
};

/* The shared store, opened by the first run that needs it. NULL, with *rc, when it cannot be. */
static struct store *store_get(struct batch *b, int *rc)
{
	struct store *st;

	pthread_mutex_lock(&b->store_lock);
	if (b->st == NULL && b->store_rc == 0)
		b->store_rc = store_open(&b->st, b->cfg->store.db, STORE_RW);
	st = b->st;
	*rc = b->store_rc;
	pthread_mutex_unlock(&b->store_lock);
	return st;
}

/* Replay j->file with c (the worker's copy) and store its run. */
static void one(struct batch *b, struct job *j, struct cfg *c)
{
	struct run_opts ro = {
		.wheel = b->o->wheel, .realtime = b->o->realtime, .stop = b->o->stop,
		.store_lock = &b->store_lock,
	};
	struct store *st;
	struct run *run = NULL;
	int rc;

	*c = *b->cfg;
	if ((rc = cfg_put_path(c->acq.file, sizeof(c->acq.file), j->file, "a file to replay")) == 0 &&
	    (rc = run_create(&run, c, &ro)) == 0) {
		pthread_mutex_lock(&b->mu);
		j->run = run;
		pthread_mutex_unlock(&b->mu);
		if ((rc = run_execute(run)) == 0)
			rc = (st = store_get(b, &rc)) ? run_store(run, st) : rc;
		pthread_mutex_lock(&b->mu);
		run_get_result(run, &j->res);
		j->run = NULL;
		pthread_mutex_unlock(&b->mu);
		run_destroy(run);
	}
	pthread_mutex_lock(&b->mu);	/* the progress line reads it */
	j->rc = rc;
	pthread_mutex_unlock(&b->mu);
	if (b->o->nfiles == 1 || rc == -EINTR)
		return;		/* finish() says it */
	if (rc < 0)
		log_err("%s: run not stored", j->file);
	else
		log_info("%s: run %lld stored, %d hits, %d accepted", j->file,
			 (long long)j->res.run_id, j->res.hits, j->res.accepted);
}

static void *worker(void *arg)
{
	struct batch *b = arg;
	struct cfg *c = malloc(sizeof(*c));

	for (;;) {
		struct job *j;

		pthread_mutex_lock(&b->mu);
		j = b->next < b->o->nfiles && !(b->o->stop && atomic_load(b->o->stop))
		    ? &b->job[b->next++] : NULL;
		pthread_mutex_unlock(&b->mu);
		if (j == NULL)
			break;
		if (c)
			one(b, j, c);
		pthread_mutex_lock(&b->mu);
		if (c == NULL)
			j->rc = -ENOMEM;
		b->finished++;
		pthread_mutex_unlock(&b->mu);
	}
	free(c);
	pthread_mutex_lock(&b->mu);
	b->running--;
	pthread_cond_broadcast(&b->cv);
	pthread_mutex_unlock(&b->mu);
	return NULL;
}

/* The progress line, until every worker is done. */
static void watch(struct batch *b)
{
	struct progress pr;

	progress_begin(&pr, b->o->quiet);
	pthread_mutex_lock(&b->mu);
	while (b->running > 0) {
		struct progress_state s = { .done = b->finished, .total = b->o->nfiles,
					    .rate = b->cfg->acq.sample_rate };
		struct timespec until;
		double part = 0;

		for (size_t i = 0; i < b->o->nfiles; i++) {
			struct job *j = &b->job[i];
			struct run_progress p = { 0 };

			if (j->run)
				run_get_progress(j->run, &p);
			else if (j->rc != 1)
				p = (struct run_progress){ .frames = j->res.frames, .hits = j->res.hits };
			s.frames += p.frames;
			s.hits += p.hits;
			part += j->run ? (p.length > 0 ? (double)p.frames / (double)p.length : 0)
				: j->rc != 1 ? 1 : 0;
		}
		s.fraction = part / (double)b->o->nfiles;
		progress_update(&pr, &s);
		clock_gettime(CLOCK_REALTIME, &until);
		until.tv_nsec += (long)(PROGRESS_PERIOD_S * 1e9);
		if (until.tv_nsec >= 1000000000L) {
			until.tv_sec++;
			until.tv_nsec -= 1000000000L;
		}
		pthread_cond_timedwait(&b->cv, &b->mu, &until);
	}
	pthread_mutex_unlock(&b->mu);
	progress_end(&pr);
}

/* Several files: one row each, in the order given. */
static void print_rows(const struct batch *b)
{
	static const struct report_col cols[] = {
		{ "file", REPORT_STR, "%-40s", NULL, NULL, 0 },
		{ "run", REPORT_INT, "%6lld", NULL, NULL, 0 },
		{ "hits", REPORT_INT, "%5lld", NULL, NULL, 0 },
		{ "accepted", REPORT_INT, "%8lld", NULL, NULL, 0 },
		{ "rejected", REPORT_INT, "%8lld", NULL, NULL, 0 },
		{ "result", REPORT_STR, "%-11s", NULL, NULL, 0 },
	};
	struct report_rows rr;

	report_rows_begin(&rr, stdout, b->o->fmt, cols, REPORT_N(cols));
	for (size_t i = 0; i < b->o->nfiles; i++) {
		const struct job *j = &b->job[i];
		bool ok = j->rc == 0;
		struct report_val v[] = {
			REPORT_STRV(j->file),
			ok ? REPORT_INTV(j->res.run_id) : REPORT_NULLV,
			ok ? REPORT_INTV(j->res.hits) : REPORT_NULLV,
			ok ? REPORT_INTV(j->res.accepted) : REPORT_NULLV,
			ok ? REPORT_INTV(j->res.rejected) : REPORT_NULLV,
			REPORT_STRV(ok ? "stored" : j->rc == 1 || j->rc == -EINTR ? "interrupted"
				    : "failed"),
		};

		report_row(&rr, v);
	}
	report_rows_end(&rr, "no files");
}

/* The exit status, and what one file's replay always printed. */
static int finish(struct batch *b)
{
	int failed = 0, sig = b->o->stop ? atomic_load(b->o->stop) : 0;

	for (size_t i = 0; i < b->o->nfiles; i++)
		failed += b->job[i].rc != 0;
	if (sig) {
		log_err("interrupted by signal %d: %s", sig, b->o->nfiles == 1 ? "nothing stored"
			: "the runs not finished are not stored");
		if (b->o->nfiles > 1)
			print_rows(b);
		return 128 + sig;
	}
	if (b->o->nfiles > 1) {
		print_rows(b);
		return failed ? 1 : 0;
	}
	if (b->job[0].rc != 0) {
		log_err("%s: run not stored", b->job[0].file);
		return 1;
	}
	log_info("%d hits judged; from a complete record to its verdict and the updated "
		 "averages: mean %.2f ms, max %.2f ms", b->job[0].res.hits, b->job[0].res.hit_ms_mean,
		 b->job[0].res.hit_ms_max);
	return report_summary(b->st, b->job[0].res.run_id, b->o->fmt, stdout) < 0 ? 1 : 0;
}

int batch_replay(const struct cfg *c, const struct batch_opts *o)
{
	struct batch b = { .cfg = c, .o = o };
	pthread_t t[BATCH_MAX_JOBS];
	int jobs = o->jobs < 1 ? 1 : o->jobs > BATCH_MAX_JOBS ? BATCH_MAX_JOBS : o->jobs, rc, started;

	if ((size_t)jobs > o->nfiles)
		jobs = (int)o->nfiles;
	if ((b.job = calloc(o->nfiles, sizeof(*b.job))) == NULL) {
		log_err("out of memory for %zu files", o->nfiles);
		return 1;
	}
	for (size_t i = 0; i < o->nfiles; i++)
		b.job[i] = (struct job){ .file = o->files[i], .rc = 1 };
	pthread_mutex_init(&b.mu, NULL);
	pthread_cond_init(&b.cv, NULL);
	pthread_mutex_init(&b.store_lock, NULL);
	fftw_make_planner_thread_safe();	/* runs plan their FFTs at once */
	for (started = 0; started < jobs; started++) {
		pthread_mutex_lock(&b.mu);
		b.running++;
		pthread_mutex_unlock(&b.mu);
		if ((rc = thread_start(&t[started], worker, &b)) < 0) {
			log_err("cannot start a replay thread: %s", strerror(-rc));
			pthread_mutex_lock(&b.mu);
			b.running--;
			pthread_mutex_unlock(&b.mu);
			break;
		}
	}
	watch(&b);
	for (int i = 0; i < started; i++)
		pthread_join(t[i], NULL);
	rc = finish(&b);
	store_close(b.st);
	free(b.job);
	pthread_mutex_destroy(&b.mu);
	pthread_cond_destroy(&b.cv);
	pthread_mutex_destroy(&b.store_lock);
	return rc;
}

/* ---- the files of a directory ------------------------------------------ */

/* Does name end in an extension libsndfile reads? */
static bool is_recording(const char *name)
{
	const char *dot = strrchr(name, '.');
	int n = 0;

	if (dot == NULL || dot == name)
		return false;
	sf_command(NULL, SFC_GET_FORMAT_MAJOR_COUNT, &n, sizeof(n));
	for (int i = 0; i < n; i++) {
		SF_FORMAT_INFO fi = { .format = i };

		if (sf_command(NULL, SFC_GET_FORMAT_MAJOR, &fi, sizeof(fi)) == 0 && fi.extension &&
		    strcasecmp(dot + 1, fi.extension) == 0)
			return true;
	}
	return strcasecmp(dot + 1, "aif") == 0 || strcasecmp(dot + 1, "wave") == 0;
}

static int by_name(const void *a, const void *b)
{
	return strcmp(*(char *const *)a, *(char *const *)b);
}

/* Append a copy of path to *v [*n, capacity *cap]. 0 or -ENOMEM. */
static int push(char ***v, size_t *n, size_t *cap, const char *path)
{
	if (vec_grow(v, cap, *n, sizeof(**v), 16) < 0 || ((*v)[*n] = strdup(path)) == NULL)
		return -ENOMEM;
	(*n)++;
	return 0;
}

/* The recordings of directory dir, sorted, appended. 0, -ENOENT or -ENOMEM. */
static int expand_dir(const char *dir, char ***v, size_t *n, size_t *cap)
{
	DIR *d = opendir(dir);
	struct dirent *e;
	size_t first = *n;
	int rc = 0;

	if (d == NULL) {
		log_err("%s: cannot read the directory: %s", dir, strerror(errno));
		return -ENOENT;
	}
	while (rc == 0 && (e = readdir(d)) != NULL) {
		char path[4096];
		struct stat sb;

		if (e->d_name[0] == '.' || !is_recording(e->d_name))
			continue;
		if (snprintf(path, sizeof(path), "%s/%s", dir, e->d_name) >= (int)sizeof(path))
			continue;
		if (stat(path, &sb) == 0 && S_ISREG(sb.st_mode))
			rc = push(v, n, cap, path);
	}
	closedir(d);
	if (rc == 0 && *n == first) {
		log_err("%s: is a directory that holds no recording (no file with an extension "
			"libsndfile reads)", dir);
		rc = -ENOENT;
	}
	qsort(*v + first, *n - first, sizeof(**v), by_name);
	return rc;
}

int batch_expand(char *const *paths, size_t npaths, char ***files, size_t *nfiles)
{
	char **v = NULL;
	size_t n = 0, cap = 0;
	int rc = 0;

	for (size_t i = 0; i < npaths && rc == 0; i++) {
		struct stat sb;

		if (stat(paths[i], &sb) == 0 && S_ISDIR(sb.st_mode))
			rc = expand_dir(paths[i], &v, &n, &cap);
		else
			rc = push(&v, &n, &cap, paths[i]);	/* the run names what is wrong with it */
	}
	if (rc == -ENOMEM)
		log_err("out of memory listing the files to replay");
	if (rc < 0) {
		batch_free(v, n);
		return rc;
	}
	*files = v;
	*nfiles = n;
	return 0;
}

void batch_free(char **files, size_t nfiles)
{
	for (size_t i = 0; files && i < nfiles; i++)
		free(files[i]);
	free(files);
}
