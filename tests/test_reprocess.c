/*
 * test_reprocess.c - impactctl reprocess: with unchanged settings the new
 * run is bit for bit its parent; with the rectangular window instead of the
 * exponential one, each mode's peak level changes as the closed form says
 * (a decaying mode e^{-sigma t} seen through e^{-a t} peaks at 1/(sigma+a)
 * instead of 1/sigma: the ratio is sigma/(sigma+a)), and the window-corrected
 * damping ratios agree, as do the refitted modes. What the records were
 * cut with cannot change. --all does it for every original run of a wheel.
 * A reprocessed run keeps its parent's identity and gets its own time.
 */
#include "harness.h"

#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *dir;
static char db[600], impactctl[512];

static int setup(void **state)
{
	(void)state;
	dir = h_tmpdir();
	snprintf(db, sizeof(db), "%s/re.db", dir);
	snprintf(impactctl, sizeof(impactctl), "%s/impactctl", BUILD_DIR);
	return h_replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", db, NULL) == 0 ? 0 : -1;
}

static int teardown(void **state)
{
	(void)state;
	h_rmdir(dir);
	return 0;
}

static int reprocess(const char *set)
{
	char *argv[] = { impactctl, "--db", db, "reprocess", "1", "--set", (char *)set, NULL };

	if (set == NULL)
		argv[4 + 1] = NULL;
	return h_run(argv, NULL, NULL);
}

static void test_unchanged_is_bit_identical(void **s)
{
	static const char *const sql[] = {
		"SELECT channel, quantity, frequency_hz, magnitude, phase_deg, coherence"
		" FROM spectrum_lines WHERE run_id = ? ORDER BY channel, quantity, frequency_hz",
		"SELECT channel, kind, frequency_hz, level_db, damping_ratio, coherence"
		" FROM peaks WHERE run_id = ? ORDER BY channel, frequency_hz",
		"SELECT idx, sample_index, time_s, status, reason, double_hit_ratio"
		" FROM hits WHERE run_id = ? ORDER BY idx",
		"SELECT position, name, noise_floor FROM channels WHERE run_id = ? ORDER BY position",
		"SELECT hit_idx, start_frame, data FROM hit_records WHERE run_id = ? ORDER BY hit_idx",
		"SELECT n, frequency_hz, damping_ratio, stable_orders, mpc, source FROM modes"
		" WHERE run_id = ? ORDER BY n",
		"SELECT n, channel, magnitude, phase_deg FROM mode_shapes WHERE run_id = ? ORDER BY n, channel",
		"SELECT model_order, frequency_hz, damping_ratio, status FROM stability WHERE run_id = ?"
		" ORDER BY model_order, frequency_hz",
	};
	sqlite3 *d;
	sqlite3_stmt *q;
	long rows = 0;

	(void)s;
	assert_int_equal(reprocess(NULL), 0);			/* run 2 */
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	sqlite3_prepare_v2(d, "SELECT parent_run_id, source = (SELECT source FROM runs WHERE id = 1),"
			      " source_sha256 = (SELECT source_sha256 FROM runs WHERE id = 1),"
			      " config = (SELECT config FROM runs WHERE id = 1) FROM runs WHERE id = 2",
			   -1, &q, NULL);
	assert_int_equal(sqlite3_step(q), SQLITE_ROW);
	assert_int_equal(sqlite3_column_int(q, 0), 1);		/* linked to its parent */
	assert_int_equal(sqlite3_column_int(q, 1), 1);
	assert_int_equal(sqlite3_column_int(q, 2), 1);
	assert_int_equal(sqlite3_column_int(q, 3), 1);
	sqlite3_finalize(q);
	sqlite3_close(d);
	for (size_t i = 0; i < sizeof(sql) / sizeof(sql[0]); i++)
		rows += h_same_rows(db, sql[i], 1, 2);
	assert_true(rows > 50000);
}

static void test_window_closed_form(void **s)
{
	struct h_fix fx;
	sqlite3 *d;
	sqlite3_stmt *q;
	double a;
	int checked = 0;

	(void)s;
	h_fix_load(&fx, "wheel_hammer_25k6");
	assert_int_equal(reprocess("analysis.window=rect"), 0);	/* run 3 */
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	sqlite3_prepare_v2(d, "SELECT exp_decay_per_s FROM runs WHERE id = 1", -1, &q, NULL);
	assert_int_equal(sqlite3_step(q), SQLITE_ROW);
	a = sqlite3_column_double(q, 0);
	sqlite3_finalize(q);
	assert_true(a > 1);
	sqlite3_prepare_v2(d, "SELECT window, exp_decay_per_s, parent_run_id FROM runs WHERE id = 3", -1, &q, NULL);
	assert_int_equal(sqlite3_step(q), SQLITE_ROW);
	assert_string_equal((const char *)sqlite3_column_text(q, 0), "rect");
	assert_near(sqlite3_column_double(q, 1), 0, 0);
	assert_int_equal(sqlite3_column_int(q, 2), 1);
	sqlite3_finalize(q);
	/* for every radial-dominated mode: the level ratio, and the damping */
	sqlite3_prepare_v2(d,
		"SELECT e.level_db - r.level_db, e.damping_ratio, r.damping_ratio FROM peaks e, peaks r"
		" WHERE e.run_id = 1 AND r.run_id = 3 AND e.channel = 'radial' AND r.channel = 'radial'"
		" AND e.kind = 'peak' AND r.kind = 'peak' AND abs(e.frequency_hz - ?1) < 3"
		" AND abs(r.frequency_hz - ?1) < 3", -1, &q, NULL);
	for (int m = 0; m < fx.nm; m++) {
		int c = h_fix_channel(&fx, "radial");
		double sigma = fx.m[m].zeta * 2 * M_PI * fx.m[m].f, dl;

		if (fx.m[m].id[0] != 'r' || fx.m[m].res[c] <= 0)	/* the radial modes */
			continue;
		sqlite3_reset(q);
		sqlite3_bind_double(q, 1, fx.m[m].f);
		assert_int_equal(sqlite3_step(q), SQLITE_ROW);
		dl = sqlite3_column_double(q, 0);
		assert_near(dl, 20 * log10(sigma / (sigma + a)), 0.1);
		if (sqlite3_column_type(q, 1) != SQLITE_NULL && sqlite3_column_type(q, 2) != SQLITE_NULL)
			assert_near(sqlite3_column_double(q, 1), sqlite3_column_double(q, 2),
				    0.05 * sqlite3_column_double(q, 2));
		checked++;
	}
	sqlite3_finalize(q);
	/*
	 * The refit: the same modes through the other window, the exponential
	 * one's decay taken out of its poles (the fixture's truth, within 0.1 %
	 * and 10 %, is test_modes'): within 0.01 % and 2 % of each other.
	 */
	sqlite3_prepare_v2(d, "SELECT e.frequency_hz, r.frequency_hz, e.damping_ratio, r.damping_ratio"
			      " FROM modes e JOIN modes r ON r.run_id = 3 AND r.n = e.n WHERE e.run_id = 1",
			   -1, &q, NULL);
	checked = 0;
	while (sqlite3_step(q) == SQLITE_ROW) {
		assert_near(sqlite3_column_double(q, 0), sqlite3_column_double(q, 1),
			    1e-4 * sqlite3_column_double(q, 0));
		assert_near(sqlite3_column_double(q, 2), sqlite3_column_double(q, 3),
			    0.02 * sqlite3_column_double(q, 2));
		checked++;
	}
	sqlite3_finalize(q);
	sqlite3_close(d);
	assert_int_equal(checked, 10);
}

/* Occurrences of needle in text. */
static int count(const char *text, const char *needle)
{
	int n = 0;

	for (const char *p = text; (p = strstr(p, needle)) != NULL; p++)
		n++;
	return n;
}

/*
 * --all: every original run of a wheel, each new run bit for bit its
 * parent; a run without records is named and fails (exit 1) while the
 * others are stored; the reprocessed runs are not taken again.
 */
static void test_all_of_a_wheel(void **s)
{
	char exe[512], file[1024], conf[1024], out[600], err[600], *text;
	char *off[] = { exe, "--replay", file, "--config", conf, "--db", db, "--wheel", "W-A",
			"--set", "store.keep_records=off", NULL };
	char *all[] = { impactctl, "--db", db, "reprocess", "--wheel", "W-A", "--all", "--json", NULL };
	long long first, bare, second, other;

	(void)s;
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(file, sizeof(file), "%s/wheel_hammer_25k6.wav", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_hammer_25k6.conf", FIXTURE_DIR);
	snprintf(out, sizeof(out), "%s/all.out", dir);
	snprintf(err, sizeof(err), "%s/all.err", dir);
	assert_int_equal(h_replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", db, "W-A"), 0);
	first = h_sql_int(db, "SELECT max(id) FROM runs");
	assert_int_equal(h_run(off, NULL, NULL), 0);
	bare = first + 1;
	assert_int_equal(h_replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", db, "W-A"), 0);
	second = first + 2;
	assert_int_equal(h_replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", db, "W-B"), 0);
	other = first + 3;
	assert_int_equal(h_run(all, out, err), 1);
	text = h_slurp(err);
	{
		char want[64];

		snprintf(want, sizeof(want), "run %lld: not reprocessed", bare);
		assert_non_null(strstr(text, want));
	}
	free(text);
	text = h_slurp(out);
	{
		char row[128];

		snprintf(row, sizeof(row), "{\"parent\": %lld, \"run\": %lld, \"result\": \"stored\"}",
			 first, other + 1);
		assert_non_null(strstr(text, row));
		snprintf(row, sizeof(row), "{\"parent\": %lld, \"run\": null, \"result\": \"failed\"}",
			 bare);
		assert_non_null(strstr(text, row));
		snprintf(row, sizeof(row), "{\"parent\": %lld, \"run\": %lld, \"result\": \"stored\"}",
			 second, other + 2);
		assert_non_null(strstr(text, row));
	}
	free(text);
	assert_true(h_same_rows(db, "SELECT channel, quantity, frequency_hz, magnitude, phase_deg,"
				" coherence FROM spectrum_lines WHERE run_id = ? ORDER BY channel, quantity,"
				" frequency_hz", first, other + 1) > 10000);
	assert_true(h_same_rows(db, "SELECT idx, sample_index, status, reason FROM hits"
				" WHERE run_id = ? ORDER BY idx", second, other + 2) > 0);
	assert_int_equal(h_sql_int(db, "SELECT count(*) FROM runs WHERE wheel = 'W-B'"), 1);
	/* again: the two originals with records, and the one without, not their children */
	assert_int_equal(h_run(all, out, err), 1);
	text = h_slurp(out);
	assert_int_equal(count(text, "\"parent\": "), 3);
	assert_int_equal(count(text, "\"stored\""), 2);
	free(text);
}

static void test_reprocess_errors(void **s)
{
	char *norun[] = { impactctl, "--db", db, "reprocess", "99", NULL };

	(void)s;
	assert_int_equal(reprocess("analysis.block=8192"), 2);		/* the records' length */
	assert_int_equal(reprocess("trigger.pretrigger=0.002"), 2);
	assert_int_equal(reprocess("analysis.window=hann"), 2);		/* not a window */
	assert_int_equal(h_run(norun, NULL, NULL), 1);
}

/*
 * A reprocessed run keeps its parent's wheel, operator, notes and
 * measurement start, and gets its own stored time: "newest last" lists it
 * after a run measured later but stored before it.
 */
static void test_keeps_identity_gets_own_time(void **s)
{
	char a[24], c[24], out[700], *text, *pa, *pb, *pc;
	char *re[] = { impactctl, "--db", db, "reprocess", a, NULL };
	char *runs[] = { impactctl, "--db", db, "runs", "--wheel", "W-ID", "--json", NULL };
	char sql[300];
	long long ra, rb, rc;

	(void)s;
	assert_int_equal(h_replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", db, "W-ID"), 0);
	ra = h_sql_int(db, "SELECT max(id) FROM runs");
	snprintf(sql, sizeof(sql), "UPDATE runs SET operator = 'ann', notes = 'axle 2, left',"
		 " started_at = '2026-01-05T08:00:00Z', stored_at = '2026-01-05T08:01:00Z' WHERE id = %lld", ra);
	{	/* as a session of the operator's, measured in January, would have stored it */
		sqlite3 *d;

		assert_int_equal(sqlite3_open(db, &d), SQLITE_OK);
		assert_int_equal(sqlite3_exec(d, sql, NULL, NULL, NULL), SQLITE_OK);
		sqlite3_close(d);
	}
	assert_int_equal(h_replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", db, "W-ID"), 0);
	rb = h_sql_int(db, "SELECT max(id) FROM runs");
	snprintf(a, sizeof(a), "%lld", ra);
	assert_int_equal(h_run(re, NULL, NULL), 0);
	rc = h_sql_int(db, "SELECT max(id) FROM runs");
	snprintf(sql, sizeof(sql), "SELECT count(*) FROM runs c JOIN runs p ON p.id = c.parent_run_id"
		 " WHERE c.id = %lld AND c.wheel = 'W-ID' AND c.operator = 'ann' AND c.notes = 'axle 2, left'"
		 " AND c.started_at = '2026-01-05T08:00:00Z' AND c.stored_at > p.stored_at"
		 " AND c.stored_at >= (SELECT stored_at FROM runs WHERE id = %lld)", rc, rb);
	assert_int_equal(h_sql_int(db, sql), 1);
	snprintf(out, sizeof(out), "%s/runs.json", dir);
	assert_int_equal(h_run(runs, out, NULL), 0);
	text = h_slurp(out);
	snprintf(c, sizeof(c), "\"id\": %lld,", ra);
	assert_non_null(pa = strstr(text, c));
	snprintf(c, sizeof(c), "\"id\": %lld,", rb);
	assert_non_null(pb = strstr(text, c));
	snprintf(c, sizeof(c), "\"id\": %lld,", rc);
	assert_non_null(pc = strstr(text, c));
	assert_true(pa < pb && pb < pc);	/* in the order they were stored */
	free(text);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_unchanged_is_bit_identical),
		cmocka_unit_test(test_window_closed_form),
		cmocka_unit_test(test_reprocess_errors),
		cmocka_unit_test(test_all_of_a_wheel),
		cmocka_unit_test(test_keeps_identity_gets_own_time),
	};

	return cmocka_run_group_tests_name("reprocess", tests, setup, teardown);
}
