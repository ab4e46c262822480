/*
 * harness.h - shared helpers of the cmocka tests.
 *
 * Numeric asserts (cmocka 1.1.5 has none for doubles), temporary
 * directories, running the built programs, capturing stderr, and reading a
 * fixture spec (fixtures/NAME.fix) as the truth a test checks results against.
 */
#ifndef IMPACTD_TEST_HARNESS_H
#define IMPACTD_TEST_HARNESS_H

#include <math.h>
#include <stdarg.h>
#include <stddef.h>
#include <stdint.h>
#include <setjmp.h>
#include <cmocka.h>

#define assert_near(a, b, tol) do {                                           \
		double a_ = (a), b_ = (b), t_ = (tol);                        \
		if (!(fabs(a_ - b_) <= t_))                                   \
			fail_msg("%s = %.17g, expected %.17g +/- %g", #a, a_, b_, t_); \
	} while (0)

/* Make a fresh temporary directory; returns its path (static storage per call slot). */
const char *h_tmpdir(void);
/*
 * Run run of db, made with configuration conf: its averaged spectrum of
 * the first channel equals, bit for bit, spec's average of the stored
 * records of hits [nhits] (1-based, in this order); fails the test
 * otherwise.
 */
void h_spectrum_is_average_of(const char *db, const char *conf, long long run, const int *hits,
			      int nhits);
/*
 * HTTP on 127.0.0.1:port: raw [len] sent as it is, or method path (with
 * the X-Impactd-Token header when tok), Connection: close. The answer is
 * read until it is whole (its Content-Length) or closed: all of it into
 * *answer, or its body into *body (malloc'ed). Returns the status code,
 * 0 when none came.
 */
/* A connection to 127.0.0.1:port (fails the test when refused). */
int h_http_connect(int port);
int h_http_raw(int port, const char *raw, size_t len, char **answer);
int h_http(int port, const char *method, const char *path, const char *tok, char **body);
/*
 * The address and token a daemon on socket sock wrote to SOCK.web (waits
 * up to 10 s for it): url [ulen], token [tlen], *port. 0 or -1.
 */
int h_web_address(const char *sock, char *url, size_t ulen, char *token, size_t tlen, int *port);
/* A daemon serving its page over a fixture's recording (h_page_daemon). */
struct h_daemon {
	char sock[600], conf[600], db[600], errlog[600];	/* in h_dir */
	char url[256], token[80];	/* the page's address and its actions' token */
	int port, pid;
};
/*
 * Start impactd on fixtures/NAME.conf replaying GEN_DIR/FILE, serving the
 * page (www/ of the source tree) on a free loopback port, its store in
 * h_dir. 0 when its page's address is known, else -1.
 */
int h_page_daemon(struct h_daemon *d, const char *name, const char *file);
/*
 * The same over the loopback iiod simulator at port (tests/fake_iiod.py):
 * the fixture's configuration on the iio driver, its device cf_axi_adc.
 */
int h_page_daemon_iio(struct h_daemon *d, const char *name, int port);
/*
 * A 24-bit fixture file (GEN_DIR/FILE) as the counts a device streams:
 * interleaved int32 of 24-bit values, into out_path, for h_sim_start. nch:
 * the channels it must have.
 */
void h_fixture_counts(const char *file, int nch, const char *out_path);
/*
 * The page at url as headless Chromium rendered it after its scripts ran
 * (--dump-dom, its profile in h_dir; fails the test without Chromium).
 * Returns the DOM, malloc'd.
 */
char *h_browser_dom(const char *url);
/*
 * A group's scratch directory: h_dir_setup makes it (h_tmpdir) into h_dir,
 * h_dir_teardown removes it; pass them to cmocka_run_group_tests.
 */
extern const char *h_dir;
int h_dir_setup(void **state);
int h_dir_teardown(void **state);
/* rm -rf a directory made by h_tmpdir. */
void h_rmdir(const char *dir);

/*
 * Run argv[0] with argv (NULL-terminated), stdout to out_path and stderr to
 * err_path (either may be NULL = /dev/null). Returns the exit status, or
 * 128 + signal.
 */
int h_run(char *const argv[], const char *out_path, const char *err_path);
/*
 * build/impactd --replay the generated fixture NAME (GEN_DIR/file, config
 * fixtures/NAME.conf) into db, with --wheel wheel when not NULL. Returns
 * the exit status.
 */
int h_replay(const char *name, const char *file, const char *db, const char *wheel);
/*
 * Run sql (one parameter: a run id) for run a and run b of db, and fail
 * unless every row and column is the same, floats bit for bit. Returns the
 * number of rows compared.
 */
long h_same_rows(const char *db, const char *sql, long long a, long long b);
/*
 * Start argv[0] with argv in the background, stdout to out_path (NULL:
 * /dev/null), stderr to err_path, with the environment plus extra_env
 * ("NAME=value", or NULL). Returns the pid (fails the test when it cannot
 * start).
 */
int h_spawn(char *const argv[], const char *out_path, const char *err_path, const char *extra_env);
/* SIGKILL and reap pid when it is still running (a test's cleanup); pid <= 0: no-op. */
void h_kill(int pid);
/*
 * The first column of the first row of sql on the database at path, as an
 * integer (-1: no row). It and h_same_rows have record_floats(data): a
 * stored record's values, every channel's float32 back to back.
 */
long long h_sql_int(const char *path, const char *sql);
/* The same, but -1 (no failure) while the database or its schema is not there yet. */
long long h_sql_try(const char *path, const char *sql);
/* Read a whole file into a malloc'ed NUL-terminated string (NULL if absent). */
char *h_slurp(const char *path);
/* Whether the file exists. */
int h_exists(const char *path);

/* Capture this process's stderr into a buffer between begin and end. */
void h_stderr_begin(void);
/* Returns the captured text (static buffer, valid until the next begin). */
const char *h_stderr_end(void);

/* ---- the daemon's control socket, and the iio simulator ------------------ */

/*
 * Run build/impactctl --socket sock ARGS (NULL-terminated), its output in
 * files of dir; *out and *err (err may be NULL): its stdout and stderr,
 * malloc'ed. Returns its exit status.
 */
int h_impactctl(const char *sock, const char *dir, char **out, char **err, char *const args[]);
/* The same with --db db (the store) for --socket. */
int h_impactctl_db(const char *db, const char *dir, char **out, char **err, char *const args[]);
/* Connect to the daemon's socket at path and send req (one JSON line); returns the fd. */
int h_ctl_connect(const char *path, const char *req);
/* The next line from fd within timeout_ms, newline removed, in buf [size: len]; "" on timeout. */
const char *h_next_line(int fd, char *buf, size_t len, int timeout_ms);
/* Skip lines of fd until one contains needle (each within timeout_ms); fails otherwise. */
void h_wait_line(int fd, const char *needle, int timeout_ms);
/*
 * Start tests/fake_iiod.py streaming the interleaved int32 counts of
 * data_path (nch per frame), with extra options (NULL-terminated, may be
 * NULL). *port: where it listens on 127.0.0.1. Returns its pid.
 */
int h_sim_start(const char *data_path, int nch, char *const *extra, int *port);
/* Stop the simulator started by h_sim_start. */
void h_sim_stop(int pid);

/* ---- fixture truth ---------------------------------------------------- */

#define H_MAXM 32
#define H_MAXH 64
#define H_MAXC 8

struct h_mode {
	char id[32];
	double f, zeta;
	double res[H_MAXC];	/* by channel position in the spec */
	int visible[H_MAXC];
	char predicted[64];	/* "radial 2 ring": the prediction it stands for, or "" */
	double offset_percent;	/* its offset from that prediction */
};

struct h_hit {
	double t, force, width;
	double second_delay, second_force;	/* a second contact [s], [N]; 0 = none */
	char expect[32];	/* accepted, double_hit, overload, truncated, below */
};

struct h_fix {
	char output[256];
	double rate;
	double noise_v;		/* white noise rms [V] on every channel */
	int nch;
	char ch[H_MAXC][32];
	int force[H_MAXC];
	double sens[H_MAXC];	/* mV/g or mV/N */
	struct h_mode m[H_MAXM];
	int nm;
	struct h_hit h[H_MAXH];
	int nh;
};

/* Parse fixtures/NAME.fix. Returns 0 or fails the test. */
int h_fix_load(struct h_fix *f, const char *name);
/* Position of a channel in the spec, or -1. */
int h_fix_channel(const struct h_fix *f, const char *name);

/*
 * A PostgreSQL 15 server of the test's own in dir: initdb there, Unix
 * socket only (dir/pgsock/.s.PGSQL.5432), as an unprivileged user (nobody when
 * the test runs as root). Its URL into url [len]. Returns 0, or -1 when
 * the server's programs are not installed (the caller skips).
 */
int h_pg_start(const char *dir, char *url, size_t len);
/* Stop it (fast: sessions are cut), and start it again on the same data (0, or the failure). */
void h_pg_stop(const char *dir);
int h_pg_resume(const char *dir);
/* The first column of the first row of sql, by psql (an independent client); -1 on failure. */
long long h_pg_int(const char *url, const char *sql);

#endif
