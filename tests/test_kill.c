/*
 * test_kill.c - SIGKILL while a run is being written leaves no partial run.
 *
 * impactd opens the database only once the stream is processed, and
 * writes the run in one transaction: its WAL file grows while the run is
 * written. The test anchors each kill to that growth, not to a clock (a
 * loaded machine stretches every delay): it watches the WAL of the running
 * process and kills it once the WAL has reached a fraction of the size a
 * whole run gives it, fractions spread over the write. After every kill it
 * checks that the database passes integrity_check and that every run in it
 * is complete; a kill before COMMIT must leave no run behind.
 */
#include "harness.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <stdbool.h>
#include <spawn.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

static pid_t start(char *const argv[])
{
	posix_spawn_file_actions_t fa;
	pid_t pid;

	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_addopen(&fa, 1, "/dev/null", O_WRONLY, 0);
	posix_spawn_file_actions_addopen(&fa, 2, "/dev/null", O_WRONLY, 0);
	if (posix_spawn(&pid, argv[0], &fa, NULL, argv, environ) != 0)
		fail_msg("spawn failed");
	posix_spawn_file_actions_destroy(&fa);
	return pid;
}

static long scalar(sqlite3 *db, const char *sql, long long arg)
{
	sqlite3_stmt *st;
	long v;

	if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) != SQLITE_OK)
		fail_msg("%s: %s", sql, sqlite3_errmsg(db));
	if (arg >= 0)
		sqlite3_bind_int64(st, 1, arg);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	v = sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	return v;
}

/* integrity_check, and every run complete: its hits, spectra and peaks. */
static long check_consistent(const char *path, long bins)
{
	sqlite3 *db;
	sqlite3_stmt *st;
	long runs;

	/* read-write, as the next impactd would: recovery of the WAL happens here */
	if (sqlite3_open_v2(path, &db, SQLITE_OPEN_READWRITE, NULL) != SQLITE_OK)
		fail_msg("cannot open %s", path);
	sqlite3_prepare_v2(db, "PRAGMA integrity_check", -1, &st, NULL);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	assert_string_equal((const char *)sqlite3_column_text(st, 0), "ok");
	sqlite3_finalize(st);
	runs = scalar(db, "SELECT count(*) FROM runs", -1);
	for (long id = 1; id <= runs; id++) {
		long hits = scalar(db, "SELECT count(*) FROM hits WHERE run_id = ?", id);
		long counted = scalar(db, "SELECT accepted + rejected FROM runs WHERE id = ?", id);
		long lines = scalar(db, "SELECT count(*) FROM spectrum_lines WHERE run_id = ?", id);
		long spectra = scalar(db, "SELECT count(*) FROM spectra WHERE run_id = ?", id);
		long peaks = scalar(db, "SELECT count(*) FROM peaks WHERE run_id = ?", id);

		assert_int_equal(scalar(db, "SELECT count(*) FROM runs WHERE id = ?", id), 1);
		assert_true(hits > 0);
		assert_int_equal(hits, counted);
		/* force spectrum + 4 quantities on 2 responses (receptance lacks 0 Hz) */
		assert_int_equal(spectra, 9);
		assert_int_equal(lines, 9 * bins - 2);
		assert_true(peaks > 0);
	}
	sqlite3_close(db);
	return runs;
}

/* The size of path, 0 when absent. */
static off_t size_of(const char *path)
{
	struct stat sb;

	return stat(path, &sb) == 0 ? sb.st_size : 0;
}

/*
 * Run argv and watch wal: kill the process once the WAL reaches `at`
 * bytes (at <= 0: let it finish). Returns the largest WAL size seen; *ok:
 * the process exited 0.
 */
static off_t watch_wal(char *const argv[], const char *wal, off_t at, bool *ok)
{
	struct timespec nap = { 0, 100000 };	/* 0.1 ms */
	off_t max = 0;
	pid_t pid = start(argv);
	int st = 0;

	for (;;) {
		off_t n = size_of(wal);
		pid_t w;

		max = n > max ? n : max;
		if (at > 0 && n >= at) {
			kill(pid, SIGKILL);
			while (waitpid(pid, &st, 0) < 0 && errno == EINTR)
				;
			break;
		}
		if ((w = waitpid(pid, &st, WNOHANG)) == pid)
			break;
		nanosleep(&nap, NULL);
	}
	*ok = WIFEXITED(st) && WEXITSTATUS(st) == 0;
	return max;
}

static void test_sigkill_leaves_no_partial_run(void **s)
{
	const char *dir = h_tmpdir();
	char exe[512], file[1024], conf[1024], db[600], wal[700];
	char *argv[] = { exe, "--replay", file, "--config", conf, "--db", db, NULL };
	const long bins = 65536 / 2 + 1;	/* block of the fixture's configuration */
	long runs = 0, completed;
	int mid_write = 0, attempts = 0;
	off_t full;
	bool ok;

	(void)s;
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(file, sizeof(file), "%s/wheel_hammer_float_51k2.wav", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_hammer_float_51k2.conf", FIXTURE_DIR);
	snprintf(db, sizeof(db), "%s/kill.db", dir);
	snprintf(wal, sizeof(wal), "%s-wal", db);

	/* two complete runs first: how large the WAL of a run into this database grows */
	watch_wal(argv, wal, 0, &ok);
	assert_true(ok);
	full = watch_wal(argv, wal, 0, &ok);
	assert_true(ok);
	assert_true(full > 0);
	completed = 2;
	assert_int_equal(check_consistent(db, bins), 2);

	while (mid_write < 5 && attempts < 40) {
		/* kill points spread over the write: 2 % to 92 % of a whole run's WAL */
		double frac = 0.02 + 0.9 * ((attempts * 7) % 20) / 20.0;
		off_t at = (off_t)(frac * (double)full);

		watch_wal(argv, wal, at > 0 ? at : 1, &ok);
		attempts++;
		runs = check_consistent(db, bins);
		/* a kill after COMMIT leaves a complete run; before it, none */
		assert_true(runs == completed || runs == completed + 1);
		if (!ok && runs == completed)
			mid_write++;	/* died inside the run's transaction */
		completed = runs;
	}
	printf("    %d kills, %d inside the run's transaction, %ld runs complete (WAL of a run: %lld bytes)\n",
	       attempts, mid_write, runs, (long long)full);
	assert_true(mid_write >= 5);
	h_rmdir(dir);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_sigkill_leaves_no_partial_run),
	};

	return cmocka_run_group_tests_name("kill", tests, NULL, NULL);
}
