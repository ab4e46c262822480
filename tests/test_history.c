/*
 * test_history.c - runs, show, diff and trend on a wear series: three runs
 * of one wheel whose modes are 0, 0.6 and 1.4 % higher (fixtures/
 * wheel_wear_*.fix). JSON is read back with SQLite's JSON functions.
 */
#include "harness.h"

#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

static const char *dir;
static char db[600], impactctl[512];
static sqlite3 *mem;

static int setup(void **state)
{
	char exe[512];

	(void)state;
	dir = h_tmpdir();
	snprintf(db, sizeof(db), "%s/wear.db", dir);
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(impactctl, sizeof(impactctl), "%s/impactctl", BUILD_DIR);
	for (int k = 0; k < 3; k++) {
		char file[1024], conf[1024];
		char *argv[] = { exe, "--replay", file, "--config", conf, "--db", db, "--wheel", "W-9", NULL };

		snprintf(file, sizeof(file), "%s/wheel_wear_%d.flac", GEN_DIR, k);
		snprintf(conf, sizeof(conf), "%s/wheel_wear_%d.conf", FIXTURE_DIR, k);
		if (h_run(argv, NULL, NULL) != 0)
			return -1;
	}
	return sqlite3_open(":memory:", &mem) == SQLITE_OK ? 0 : -1;
}

static int teardown(void **state)
{
	(void)state;
	sqlite3_close(mem);
	h_rmdir(dir);
	return 0;
}

/* impactctl --db db ARGS...; stdout returned (malloc'ed), exit status asserted. */
static char *ctl(int want, char *const *args)
{
	char *argv[16] = { impactctl, "--db", db };
	char out[600];
	int n = 3, rc;

	while (*args && n < 15)
		argv[n++] = *args++;
	argv[n] = NULL;
	snprintf(out, sizeof(out), "%s/out", dir);
	rc = h_run(argv, out, NULL);
	if (rc != want)
		fail_msg("impactctl %s: exit %d, expected %d", argv[3], rc, want);
	return h_slurp(out);
}

static double jsql(const char *text, const char *sql)
{
	sqlite3_stmt *st;
	double v;

	if (sqlite3_prepare_v2(mem, sql, -1, &st, NULL) != SQLITE_OK)
		fail_msg("%s: %s", sql, sqlite3_errmsg(mem));
	sqlite3_bind_text(st, 1, text, -1, SQLITE_STATIC);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	v = sqlite3_column_double(st, 0);
	sqlite3_finalize(st);
	return v;
}

static void test_runs_filters(void **s)
{
	char *t;

	(void)s;
	t = ctl(0, (char *[]){ "runs", "--wheel", "W-9", "--json", NULL });
	assert_int_equal(jsql(t, "SELECT json_array_length(?)"), 3);
	free(t);
	/* an id that looks like SQL is just an id */
	t = ctl(0, (char *[]){ "runs", "--wheel", "x' OR 1=1 --", "--json", NULL });
	assert_int_equal(jsql(t, "SELECT json_array_length(?)"), 0);
	free(t);
	t = ctl(0, (char *[]){ "runs", "--source", "wear_1", "--json", NULL });
	assert_int_equal(jsql(t, "SELECT json_array_length(?)"), 1);
	assert_int_equal(jsql(t, "SELECT json_extract(?, '$[0].id')"), 2);
	free(t);
	t = ctl(0, (char *[]){ "runs", "--since", "2999-01-01", "--json", NULL });
	assert_int_equal(jsql(t, "SELECT json_array_length(?)"), 0);
	free(t);
	t = ctl(0, (char *[]){ "runs", "--until", "2000-01-01", "--json", NULL });
	assert_int_equal(jsql(t, "SELECT json_array_length(?)"), 0);
	free(t);
	t = ctl(0, (char *[]){ "runs", "--since", "2000-01-01T00:00:00Z", "--until", "2999-12-31", "--csv", NULL });
	assert_non_null(strstr(t, "wheel_wear_2.flac"));
	free(t);
	free(ctl(2, (char *[]){ "runs", "--since", "yesterday", NULL }));
	free(ctl(2, (char *[]){ "runs", "--until", "2026-13-01", NULL }));
}

static void test_show(void **s)
{
	char *t = ctl(0, (char *[]){ "show", "2", "--json", NULL });

	(void)s;
	assert_int_equal(jsql(t, "SELECT json_valid(?)"), 1);
	assert_int_equal(jsql(t, "SELECT json_extract(?, '$.run.id')"), 2);
	assert_int_equal(jsql(t, "SELECT length(json_extract(?, '$.run.source_sha256'))"), 64);
	assert_near(jsql(t, "SELECT json_extract(?, '$.channels[0].sensitivity')"), 10, 0);
	assert_near(jsql(t, "SELECT json_extract(?, '$.run.exp_decay_per_s')"),
		    -log(0.01) * 25600 / (16384 - 1 - 128), 1e-6);
	assert_int_equal(jsql(t, "SELECT json_array_length(?, '$.impacts')"), 4);
	assert_int_equal(jsql(t, "SELECT instr(json_extract(?, '$.config'), 'sensitivity_mv_g = 10') > 0"), 1);
	free(t);
	t = ctl(0, (char *[]){ "show", "2", NULL });
	assert_non_null(strstr(t, "sha256"));
	assert_non_null(strstr(t, "decay 7.25"));
	assert_non_null(strstr(t, "[channel axial]"));
	free(t);
	free(ctl(1, (char *[]){ "show", "99", NULL }));
}

/* diff 1 -> 3: every mode 1.4 % higher, on both channels. */
static void test_diff(void **s)
{
	char *t = ctl(0, (char *[]){ "diff", "1", "3", "--json", NULL });

	(void)s;
	assert_int_equal(jsql(t, "SELECT count(*) FROM json_each(?, '$.pairs')"), 12);
	assert_int_equal(jsql(t, "SELECT count(*) FROM json_each(?, '$.pairs') WHERE"
				 " abs(json_extract(value, '$.shift_percent') - 1.4) <= 0.1"), 12);
	free(t);
	t = ctl(0, (char *[]){ "diff", "2", "3", "--json", NULL });
	/* 1.014 / 1.006 - 1 = 0.795 % */
	assert_int_equal(jsql(t, "SELECT count(*) FROM json_each(?, '$.pairs') WHERE"
				 " abs(json_extract(value, '$.shift_percent') - 0.795) <= 0.1"), 12);
	free(t);
	free(ctl(1, (char *[]){ "diff", "1", "99", NULL }));
	free(ctl(2, (char *[]){ "diff", "1", NULL }));
}

static void test_trend(void **s)
{
	char *t = ctl(0, (char *[]){ "trend", "--wheel", "W-9", "--near", "1262", "--json", NULL });

	(void)s;
	assert_int_equal(jsql(t, "SELECT json_array_length(?, '$.series')"), 1);
	assert_int_equal(jsql(t, "SELECT json_array_length(?, '$.series[0].points')"), 3);
	assert_near(jsql(t, "SELECT json_extract(?, '$.series[0].points[0].shift_percent')"), 0, 0);
	assert_near(jsql(t, "SELECT json_extract(?, '$.series[0].points[1].shift_percent')"), 0.6, 0.1);
	assert_near(jsql(t, "SELECT json_extract(?, '$.series[0].points[2].shift_percent')"), 1.4, 0.1);
	free(t);
	/* every mode of the first run, on the axial channel */
	t = ctl(0, (char *[]){ "trend", "--wheel", "W-9", "--channel", "axial", "--json", NULL });
	assert_int_equal(jsql(t, "SELECT json_array_length(?, '$.series')"), 6);
	assert_int_equal(jsql(t, "SELECT count(*) FROM json_each(?, '$.series') WHERE"
				 " abs(json_extract(value, '$.points[2].shift_percent') - 1.4) <= 0.1"), 6);
	free(t);
	t = ctl(0, (char *[]){ "trend", "--wheel", "W-9", "--near", "2317", NULL });
	assert_non_null(strstr(t, "rose"));
	free(t);
	free(ctl(1, (char *[]){ "trend", "--wheel", "W-404", NULL }));
	free(ctl(1, (char *[]){ "trend", "--wheel", "W-9", "--near", "9000", NULL }));
	free(ctl(2, (char *[]){ "trend", NULL }));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_runs_filters),
		cmocka_unit_test(test_show),
		cmocka_unit_test(test_diff),
		cmocka_unit_test(test_trend),
	};

	return cmocka_run_group_tests_name("history", tests, setup, teardown);
}
