/*
 * test_model.c - impactctl model and compare, end to end.
 *
 * The JSON outputs are read back with SQLite's JSON functions (a parser
 * independent of the writer). compare is checked on a fixture whose modes
 * sit at the model's frequencies plus known offsets (fixtures/
 * wheel_model_offsets.fix): the run's fitted modes are what it compares,
 * each matched one a row of the modes table; and its receptance bands on a run whose
 * measured receptance is the model's own curve, where every band must read
 * 0 dB.
 */
#include "harness.h"

#include "cfg.h"
#include "store.h"
#include "wheel.h"

#include <complex.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static char impactd[512], impactctl[512];
static const char *dir;
static sqlite3 *mem;	/* an in-memory database, for its JSON functions */

static int setup(void **state)
{
	(void)state;
	snprintf(impactd, sizeof(impactd), "%s/impactd", BUILD_DIR);
	snprintf(impactctl, sizeof(impactctl), "%s/impactctl", BUILD_DIR);
	dir = h_tmpdir();
	return sqlite3_open(":memory:", &mem) == SQLITE_OK ? 0 : -1;
}

static int teardown(void **state)
{
	(void)state;
	sqlite3_close(mem);
	h_rmdir(dir);
	return 0;
}

/* Run impactctl with args; return its stdout (malloc'ed), asserting exit `want`. */
static char *ctl(int want, char *a1, char *a2, char *a3, char *a4, char *a5, char *a6, char *a7)
{
	char out[600];
	char *argv[] = { impactctl, a1, a2, a3, a4, a5, a6, a7, NULL };
	int rc;

	snprintf(out, sizeof(out), "%s/out", dir);
	rc = h_run(argv, out, NULL);
	if (rc != want)
		fail_msg("impactctl %s %s %s: exit %d, expected %d", a1, a2 ? a2 : "", a3 ? a3 : "",
			 rc, want);
	return h_slurp(out);
}

/* One number from the JSON text: json_extract(text, path). */
static double jnum(const char *text, const char *path)
{
	sqlite3_stmt *st;
	double v;

	sqlite3_prepare_v2(mem, "SELECT json_extract(?, ?)", -1, &st, NULL);
	sqlite3_bind_text(st, 1, text, -1, SQLITE_STATIC);
	sqlite3_bind_text(st, 2, path, -1, SQLITE_STATIC);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	if (sqlite3_column_type(st, 0) == SQLITE_NULL)
		fail_msg("%s: null or absent", path);
	v = sqlite3_column_double(st, 0);
	sqlite3_finalize(st);
	return v;
}

static long jcount(const char *text, const char *sql_where)
{
	char sql[512];
	sqlite3_stmt *st;
	long n;

	snprintf(sql, sizeof(sql), "SELECT count(*) FROM %s", sql_where);
	if (sqlite3_prepare_v2(mem, sql, -1, &st, NULL) != SQLITE_OK)
		fail_msg("%s: %s", sql, sqlite3_errmsg(mem));
	sqlite3_bind_text(st, 1, text, -1, SQLITE_STATIC);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	n = sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	return n;
}

static void test_model_json(void **s)
{
	static const double radial[6] = { 1262, 1805, 2317, 2922, 3691, 4662 };
	char *t = ctl(0, "model", "--json", NULL, NULL, NULL, NULL, NULL);
	char path[64];

	(void)s;
	assert_int_equal(jcount(t, "json_each(?, '$.radial')"), 6);
	for (int n = 1; n <= 6; n++) {
		snprintf(path, sizeof(path), "$.radial[%d].frequency_hz", n - 1);
		assert_near(jnum(t, path), radial[n - 1], 0.005 * radial[n - 1]);
		snprintf(path, sizeof(path), "$.radial[%d].n", n - 1);
		assert_near(jnum(t, path), n, 0);
	}
	assert_near(jnum(t, "$.radial_hub.frequency_hz"), 1678, 0.01 * 1678);
	/* axial: bending n = 2..6 and torsion n = 1..6 */
	assert_int_equal(jcount(t, "json_each(?, '$.axial') WHERE json_extract(value, '$.branch') = 'bending'"), 5);
	assert_int_equal(jcount(t, "json_each(?, '$.axial') WHERE json_extract(value, '$.branch') = 'torsion'"), 6);
	assert_near(jnum(t, "$.axial[1].frequency_hz"), 392, 0.005 * 392);	/* n = 2 bending */
	assert_near(jnum(t, "$.parameters.radius"), 0.42, 0);
	assert_near(jnum(t, "$.parameters.m_c"), 79.5, 0.1);
	free(t);
}

static void test_model_sweep_and_receptance(void **s)
{
	char *t = ctl(0, "model", "--sweep", "radius=0.30:0.60:0.05", "--json", NULL, NULL, NULL);
	char path[64];

	(void)s;
	assert_int_equal(jcount(t, "json_each(?, '$.sweep')"), 7);
	for (int n = 0; n < 4; n++)		/* Fig. 5: each falls as the radius grows */
		for (int i = 1; i < 7; i++) {
			double a, b;

			snprintf(path, sizeof(path), "$.sweep[%d].radial[%d].frequency_hz", i - 1, n);
			a = jnum(t, path);
			snprintf(path, sizeof(path), "$.sweep[%d].radial[%d].frequency_hz", i, n);
			b = jnum(t, path);
			assert_true(b < a);
		}
	assert_near(jnum(t, "$.sweep[6].value"), 0.60, 1e-9);
	free(t);
	t = ctl(0, "model", "--receptance", "radial", "--band", "100:5000", "--step", "50");
	assert_memory_equal(t, "frequency_hz,magnitude,phase_deg,tread_only_magnitude", 53);
	{
		int lines = 0;

		for (char *p = t; *p; p++)
			lines += *p == '\n';
		assert_int_equal(lines, 1 + 99);
	}
	free(t);
	/* bad input: an unknown parameter, a malformed sweep, an unknown direction */
	free(ctl(2, "model", "--sweep", "colour=1:2:1", NULL, NULL, NULL, NULL));
	free(ctl(2, "model", "--sweep", "radius=0.5:0.4:0.1", NULL, NULL, NULL, NULL));
	free(ctl(2, "model", "--receptance", "sideways", NULL, NULL, NULL, NULL));
}

/* The offsets fixture: every offset comes back, the absent modes are unmatched. */
static void test_compare_offsets(void **s)
{
	struct h_fix fx;
	char file[1024], conf[1024], db[600];
	char *argv[] = { impactd, "--replay", file, "--config", conf, "--db", db, NULL };
	char *t;
	double df = 25600.0 / 16384;

	(void)s;
	h_fix_load(&fx, "wheel_model_offsets");
	snprintf(file, sizeof(file), "%s/wheel_model_offsets.wav", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_model_offsets.conf", FIXTURE_DIR);
	snprintf(db, sizeof(db), "%s/cmp.db", dir);
	unlink(db);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	{
		char *a[] = { impactctl, "--db", db, "compare", "1", "--json", NULL };
		char out[600];

		snprintf(out, sizeof(out), "%s/cmp.json", dir);
		assert_int_equal(h_run(a, out, NULL), 0);
		t = h_slurp(out);
	}
	/* each fixture mode placed at a prediction: matched, with its offset */
	for (int m = 0; m < fx.nm; m++) {
		char where[512];
		double f_meas, dev;
		sqlite3_stmt *st;

		if (fx.m[m].predicted[0] == '\0')
			continue;
		snprintf(where, sizeof(where),
			 "SELECT json_extract(value, '$.measured_hz'), json_extract(value, '$.deviation_percent')"
			 " FROM json_each(?, '$.modes') WHERE json_extract(value, '$.direction') || ' ' ||"
			 " json_extract(value, '$.n') || ' ' || json_extract(value, '$.model') = '%s'",
			 fx.m[m].predicted);
		assert_int_equal(sqlite3_prepare_v2(mem, where, -1, &st, NULL), SQLITE_OK);
		sqlite3_bind_text(st, 1, t, -1, SQLITE_STATIC);
		if (sqlite3_step(st) != SQLITE_ROW || sqlite3_column_type(st, 0) == SQLITE_NULL)
			fail_msg("prediction '%s' not matched", fx.m[m].predicted);
		f_meas = sqlite3_column_double(st, 0);
		dev = sqlite3_column_double(st, 1);
		sqlite3_finalize(st);
		assert_near(f_meas, fx.m[m].f, fmax(0.003 * fx.m[m].f, df));
		assert_near(dev, fx.m[m].offset_percent, fmax(0.3, 100 * df / fx.m[m].f));
	}
	/* unmatched: radial ring n = 1 and 6, axial bending n = 6, every torsion mode */
	assert_int_equal(jcount(t, "json_each(?, '$.modes') WHERE json_extract(value, '$.matched') = 0"),
			 2 + 1 + 6);
	assert_int_equal(jcount(t, "json_each(?, '$.modes') WHERE json_extract(value, '$.matched') = 0"
				   " AND json_extract(value, '$.measured_hz') IS NULL"), 9);
	/* unexplained: the axle mode (radial) and the disc mode (axial), nothing else */
	assert_int_equal(jcount(t, "json_each(?, '$.unexplained')"), 2);
	assert_int_equal(jcount(t, "json_each(?, '$.unexplained') WHERE json_extract(value, '$.channel')"
				   " = 'radial' AND abs(json_extract(value, '$.frequency_hz') - 180) < 2"), 1);
	assert_int_equal(jcount(t, "json_each(?, '$.unexplained') WHERE json_extract(value, '$.channel')"
				   " = 'axial' AND abs(json_extract(value, '$.frequency_hz') - 700) < 2"), 1);
	/* a hammer run: receptance bands on both channels */
	assert_true(jcount(t, "json_each(?, '$.receptance') WHERE json_extract(value, '$.lines') > 0") >= 8);
	/* the run has fitted modes: they are what was compared, each matched one a stored mode */
	assert_int_equal(jcount(t, "json_each(?) WHERE key = 'measured' AND value = 'modes'"), 1);
	{
		sqlite3 *d;
		sqlite3_stmt *st;
		int matched = 0;

		assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
		assert_int_equal(sqlite3_prepare_v2(mem, "SELECT json_extract(value, '$.measured_hz'),"
						     " json_extract(value, '$.damping_ratio') FROM json_each(?, '$.modes')"
						     " WHERE json_extract(value, '$.matched')", -1, &st, NULL), SQLITE_OK);
		sqlite3_bind_text(st, 1, t, -1, SQLITE_STATIC);
		while (sqlite3_step(st) == SQLITE_ROW) {
			sqlite3_stmt *m;

			sqlite3_prepare_v2(d, "SELECT count(*) FROM modes WHERE run_id = 1 AND"
					      " abs(frequency_hz - ?1) < 1e-6 * ?1 AND abs(damping_ratio - ?2) < 1e-6 * ?2",
					   -1, &m, NULL);
			sqlite3_bind_double(m, 1, sqlite3_column_double(st, 0));
			sqlite3_bind_double(m, 2, sqlite3_column_double(st, 1));
			assert_int_equal(sqlite3_step(m), SQLITE_ROW);
			assert_int_equal(sqlite3_column_int(m, 0), 1);
			sqlite3_finalize(m);
			matched++;
		}
		sqlite3_finalize(st);
		sqlite3_close(d);
		assert_true(matched >= 8);
	}
	free(t);
	/* a narrower tolerance leaves the 3 % mode unmatched */
	{
		char *a[] = { impactctl, "--db", db, "compare", "1", "--json", "--tolerance", "2.5", NULL };
		char out[600];

		snprintf(out, sizeof(out), "%s/cmp2.json", dir);
		assert_int_equal(h_run(a, out, NULL), 0);
		t = h_slurp(out);
		assert_int_equal(jcount(t, "json_each(?, '$.modes') WHERE json_extract(value, '$.matched') = 0"),
				 2 + 1 + 6 + 1);
		free(t);
	}
}

/* Predictions are stored with the run: a later [wheel] change leaves them be. */
static void test_predictions_frozen(void **s)
{
	char file[1024], conf[1024], db[600];
	char *argv[] = { impactd, "--replay", file, "--config", conf, "--db", db, "--set",
			 "wheel.radius=0.46", NULL };
	sqlite3 *d;
	sqlite3_stmt *st;
	double f1, f2;

	(void)s;
	snprintf(file, sizeof(file), "%s/wheel_model_offsets.wav", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_model_offsets.conf", FIXTURE_DIR);
	snprintf(db, sizeof(db), "%s/cmp.db", dir);	/* holds run 1, made with r = 0.42 */
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	sqlite3_prepare_v2(d, "SELECT frequency_hz FROM predictions WHERE run_id = ? AND"
			      " direction = 'radial' AND n = 2 AND model = 'ring'", -1, &st, NULL);
	sqlite3_bind_int(st, 1, 1);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	f1 = sqlite3_column_double(st, 0);
	sqlite3_reset(st);
	sqlite3_bind_int(st, 1, 2);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	f2 = sqlite3_column_double(st, 0);
	sqlite3_finalize(st);
	sqlite3_close(d);
	{
		struct wheel_params p;

		wheel_defaults(&p);
		assert_near(f1, wheel_radial_frequency(&p, 2), 1e-9 * f1);
		p.radius = 0.46;
		assert_near(f2, wheel_radial_frequency(&p, 2), 1e-9 * f2);
		assert_true(f2 < f1);
	}
}

/*
 * A run whose measured receptance is the model's own curve (written through
 * the store API): every band of the comparison reads 0 dB.
 */
static void test_compare_receptance_closed_form(void **s)
{
	static struct cfg c;
	static char text[16384];
	static double mag[8193];
	char db[600], *t;
	struct store *st;
	struct store_run r;
	double df = 1.0;

	(void)s;
	snprintf(db, sizeof(db), "%s/self.db", dir);
	unlink(db);
	cfg_defaults(&c);
	assert_true(cfg_format(&c, text, sizeof(text)) > 0);
	assert_int_equal(store_open(&st, db, STORE_RW), 0);
	memset(&r, 0, sizeof(r));
	snprintf(r.wheel, sizeof(r.wheel), "SELF");
	snprintf(r.source, sizeof(r.source), "model");
	snprintf(r.window, sizeof(r.window), "rect");
	snprintf(r.program_version, sizeof(r.program_version), "test");
	r.sample_rate = 16384;
	r.block = 16384;
	r.config = text;
	assert_int_equal(store_begin_run(st, &r), 0);
	for (int d = 0; d < 2; d++) {
		struct store_channel ch = { .position = d, .file_index = d, .sensitivity = 10,
					    .noise_floor = NAN };

		snprintf(ch.name, sizeof(ch.name), "%s", d ? "axial" : "radial");
		assert_int_equal(store_add_channel(st, r.id, &ch), 0);
		for (int k = 0; k < 8193; k++)
			mag[k] = k == 0 ? NAN : cabs(d ? wheel_axial_receptance(&c.wheel, 0, k * df)
						       : wheel_radial_receptance(&c.wheel, 0, k * df, 1));
		assert_int_equal(store_add_spectrum(st, r.id, ch.name, "receptance_h1", "m/N", 8193, df,
						    mag, NULL, NULL), 0);
	}
	assert_int_equal(store_commit_run(st, r.id, 0, 0), 0);
	store_close(st);
	{
		char *a[] = { impactctl, "--db", db, "compare", "1", "--json", NULL };
		char out[600];

		snprintf(out, sizeof(out), "%s/self.json", dir);
		assert_int_equal(h_run(a, out, NULL), 0);
		t = h_slurp(out);
	}
	assert_int_equal(jcount(t, "json_each(?, '$.receptance')"), 12);
	assert_int_equal(jcount(t, "json_each(?, '$.receptance') WHERE"
				   " abs(json_extract(value, '$.mean_difference_db')) < 1e-6"), 12);
	/* a run with no fitted modes (written without them) is compared by its peaks */
	assert_int_equal(jcount(t, "json_each(?) WHERE key = 'measured' AND value = 'peaks'"), 1);
	free(t);
}

/*
 * A radial mode at 1190 Hz that also shows, half as strong, on the axial
 * channel (fixtures/wheel_cross_dir.fix) sits 3.5 % above the axial n = 3
 * bending prediction, which has no mode: with the 5 % tolerance, compare
 * leaves that prediction unmatched and lists the mode as unexplained on
 * the radial channel, whether it compares fitted modes or peaks; every
 * fixture mode still matches its own prediction.
 */
static void test_compare_keeps_directions(void **s)
{
	char run[] = "1", db[600], *t;

	(void)s;
	snprintf(db, sizeof(db), "%s/cross.db", dir);
	assert_int_equal(h_replay("wheel_cross_dir", "wheel_cross_dir.flac", db, "W-X"), 0);
	for (int pass = 0; pass < 2; pass++) {
		if (pass == 1) {	/* the same run without its fitted modes: its peaks */
			sqlite3 *d;

			assert_int_equal(sqlite3_open(db, &d), SQLITE_OK);
			assert_int_equal(sqlite3_exec(d, "PRAGMA foreign_keys = ON; DELETE FROM modes",
						      NULL, NULL, NULL), SQLITE_OK);
			sqlite3_close(d);
		}
		t = ctl(0, "--db", db, "compare", run, "--json", NULL, NULL);
		assert_int_equal(jcount(t, pass ? "json_each(?) WHERE key = 'measured' AND value = 'peaks'"
					: "json_each(?) WHERE key = 'measured' AND value = 'modes'"), 1);
		assert_int_equal(jcount(t, "json_each(?, '$.modes') WHERE json_extract(value, '$.direction')"
				 " = 'axial' AND json_extract(value, '$.n') = 3 AND json_extract(value,"
				 " '$.model') = 'bending' AND json_extract(value, '$.matched') = 0"), 1);
		assert_int_equal(jcount(t, "json_each(?, '$.unexplained') WHERE json_extract(value,"
				 " '$.channel') = 'radial' AND abs(json_extract(value, '$.frequency_hz') - 1190)"
				 " < 2"), 1);
		/* the fixture's own modes: each matched within 0.2 % */
		assert_int_equal(jcount(t, "json_each(?, '$.modes') WHERE json_extract(value, '$.matched') = 1"
				 " AND abs(json_extract(value, '$.deviation_percent')) < 0.2"), 6);
		free(t);
	}
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_model_json),
		cmocka_unit_test(test_model_sweep_and_receptance),
		cmocka_unit_test(test_compare_offsets),
		cmocka_unit_test(test_predictions_frozen),
		cmocka_unit_test(test_compare_receptance_closed_form),
		cmocka_unit_test(test_compare_keeps_directions),
	};

	return cmocka_run_group_tests_name("model", tests, setup, teardown);
}
