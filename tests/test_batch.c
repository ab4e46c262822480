/*
 * test_batch.c - impactd --replay with several files, a directory, --jobs:
 * one run per file, each the run a replay of that file alone stores, bit
 * for bit; a bad file named while the others are stored; the rows in the
 * order given. Under ThreadSanitizer too (its impactd is instrumented).
 */
#include "harness.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>


/* Run a and run b of db are the same analysis of the same record. */
static void same_run(const char *db, long long a, long long b)
{
	static const char *const sql[] = {
		"SELECT idx, sample_index, time_s, status, reason, double_hit_ratio FROM hits"
		" WHERE run_id = ? ORDER BY idx",
		"SELECT hit_idx, start_frame, data FROM hit_records WHERE run_id = ? ORDER BY hit_idx",
		"SELECT channel, quantity, frequency_hz, magnitude, phase_deg, coherence"
		" FROM spectrum_lines WHERE run_id = ? ORDER BY channel, quantity, frequency_hz",
		"SELECT channel, kind, frequency_hz, level_db, damping_ratio FROM peaks WHERE run_id = ?"
		" ORDER BY channel, frequency_hz",
		"SELECT n, frequency_hz, damping_ratio, mpc FROM modes WHERE run_id = ? ORDER BY n",
		"SELECT source, source_sha256, frames, config FROM runs WHERE id = ?",
	};

	for (size_t i = 0; i < sizeof(sql) / sizeof(sql[0]); i++)
		assert_true(h_same_rows(db, sql[i], a, b) > 0);
}

/*
 * Three recordings and a missing file, two at a time: the missing one is
 * named and the run fails (exit 1); the three are stored, each equal to
 * its replay alone; the rows come in the order given.
 */
static void test_files_two_at_a_time(void **s)
{
	char exe[512], conf[1024], db[600], out[600], err[600], f[3][1024], missing[600];
	char *argv[] = { exe, "--replay", f[0], f[1], missing, f[2], "--jobs", "2", "--config",
			 conf, "--db", db, "--wheel", "W-B", NULL };
	static const char *const names[] = { "wheel_wear_0.flac", "wheel_wear_1.flac",
					     "wheel_wear_2.flac" };
	char *text, *p;
	const char *prev;

	(void)s;
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_wear_0.conf", FIXTURE_DIR);
	snprintf(db, sizeof(db), "%s/batch.db", h_dir);
	snprintf(out, sizeof(out), "%s/batch.out", h_dir);
	snprintf(err, sizeof(err), "%s/batch.err", h_dir);
	snprintf(missing, sizeof(missing), "%s/missing.flac", h_dir);
	for (int i = 0; i < 3; i++)
		snprintf(f[i], sizeof(f[i]), "%s/%s", GEN_DIR, names[i]);
	assert_int_equal(h_run(argv, out, err), 1);
	text = h_slurp(err);
	assert_non_null(strstr(text, "missing.flac: cannot open"));
	assert_non_null(strstr(text, "missing.flac: run not stored"));
	free(text);
	text = h_slurp(out);
	prev = text;
	for (int i = 0; i < 3; i++) {	/* in the order given, the missing one third */
		assert_non_null(p = strstr(prev, names[i]));
		if (i == 2)
			assert_non_null(strstr(prev, "missing.flac"));
		prev = p;
	}
	assert_non_null(strstr(text, "failed"));
	free(text);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM runs WHERE wheel = 'W-B'"), 3);
	for (int i = 0; i < 3; i++) {	/* each alone, into the same database */
		char sql[4200];
		long long batch_id;

		snprintf(sql, sizeof(sql), "SELECT id FROM runs WHERE source = '%s'", f[i]);
		batch_id = h_sql_int(db, sql);
		assert_true(batch_id > 0);
		assert_int_equal(h_replay("wheel_wear_0", names[i], db, "W-B"), 0);
		same_run(db, batch_id, h_sql_int(db, "SELECT max(id) FROM runs"));
	}
}

/* A directory: its recordings only, sorted by name; one with none is refused (exit 1). */
static void test_directory(void **s)
{
	char exe[512], conf[1024], db[600], out[600], err[600], sub[600], empty[600], path[1200];
	char *argv[] = { exe, "--replay", sub, "--config", conf, "--db", db, "--json", NULL };
	char *none[] = { exe, "--replay", empty, "--config", conf, "--db", db, NULL };
	static const char *const copies[] = { "b.flac", "a.flac", ".hidden.flac", "notes.txt" };
	char *text, *a, *b;

	(void)s;
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_wear_0.conf", FIXTURE_DIR);
	snprintf(db, sizeof(db), "%s/dir.db", h_dir);
	snprintf(out, sizeof(out), "%s/dir.out", h_dir);
	snprintf(err, sizeof(err), "%s/dir.err", h_dir);
	snprintf(sub, sizeof(sub), "%s/recordings", h_dir);
	snprintf(empty, sizeof(empty), "%s/empty", h_dir);
	assert_int_equal(mkdir(sub, 0755), 0);
	assert_int_equal(mkdir(empty, 0755), 0);
	for (size_t i = 0; i < sizeof(copies) / sizeof(copies[0]); i++) {
		char src[1024], cmd[3000];

		snprintf(src, sizeof(src), "%s/wheel_wear_%zu.flac", GEN_DIR, i % 3);
		snprintf(path, sizeof(path), "%s/%s", sub, copies[i]);
		snprintf(cmd, sizeof(cmd), "cp '%s' '%s'", src, path);
		assert_int_equal(system(cmd), 0);
	}
	assert_int_equal(h_run(argv, out, err), 0);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM runs"), 2);
	text = h_slurp(out);
	assert_non_null(a = strstr(text, "/a.flac\", \"run\": "));
	assert_non_null(b = strstr(text, "/b.flac\", \"run\": "));
	assert_true(a < b);
	assert_null(strstr(text, "hidden"));
	assert_null(strstr(text, "notes.txt"));
	free(text);
	assert_int_equal(h_run(none, out, err), 1);
	text = h_slurp(err);
	assert_non_null(strstr(text, "empty: is a directory that holds no recording"));
	free(text);
}

/* --jobs takes a count of files at once. */
static void test_jobs_refused(void **s)
{
	char exe[512], f[1024], err[600], *text;
	char *argv[] = { exe, "--replay", f, "--jobs", "0", NULL };

	(void)s;
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(f, sizeof(f), "%s/wheel_wear_0.flac", GEN_DIR);
	snprintf(err, sizeof(err), "%s/jobs.err", h_dir);
	assert_int_equal(h_run(argv, NULL, err), 2);
	text = h_slurp(err);
	assert_non_null(strstr(text, "--jobs: '0' is not a number of files at once"));
	free(text);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_files_two_at_a_time),
		cmocka_unit_test(test_directory),
		cmocka_unit_test(test_jobs_refused),
	};

	return cmocka_run_group_tests_name("batch", tests, h_dir_setup, h_dir_teardown);
}
