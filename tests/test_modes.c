/*
 * test_modes.c - the fitted modes of whole runs (build/impactd --replay,
 * then the store and impactctl modes), against the truth of each
 * generated fixture (fixtures/NAME.fix).
 *
 * For every fixture, with a hammer and without, at 25.6 and 51.2 kHz:
 * every mode in the band that the fixture shows on a channel is fitted
 * within 0.1 % in frequency and 10 % in damping, and at most 10 % of the
 * fitted modes match no mode of the truth. The fixtures modal_* hold what
 * makes a fit hard (zeta 0.1 % to 5 %, a weak mode 30 dB under the
 * strongest, a pair 0.5 % apart with different shapes, a mode beside an
 * antiresonance); the pair's shapes must come back as made. impactctl
 * modes prints the stored modes as a table, CSV and the JSON of its
 * contract (read back with SQLite's JSON functions, an independent
 * parser). The measured pyfrf-5hits recording gives its reference modes.
 */
#include "harness.h"

#include <complex.h>
#include <math.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define BAND_LO 100.0	/* the fixtures' analysis band [Hz] */
#define BAND_HI 5000.0

struct ctx {
	const char *dir;
	char db[512];
};

static int setup(void **state)
{
	static struct ctx c;

	c.dir = h_tmpdir();
	snprintf(c.db, sizeof(c.db), "%s/modes.db", c.dir);
	*state = &c;
	return 0;
}

static int teardown(void **state)
{
	struct ctx *c = *state;

	h_rmdir(c->dir);
	return 0;
}

struct fitted {
	double f, zeta;
	double complex shape[H_MAXC];	/* by the fixture's channel position */
};

/* The last run's modes, with their shapes placed by channel name. */
static int load_modes(const char *path, const struct h_fix *fx, struct fitted *m, int max)
{
	sqlite3 *db;
	sqlite3_stmt *st;
	int n = 0;

	assert_int_equal(sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	assert_int_equal(sqlite3_prepare_v2(db, "SELECT m.n, m.frequency_hz, m.damping_ratio, s.channel,"
					    " s.magnitude, s.phase_deg FROM modes m JOIN mode_shapes s"
					    " ON s.run_id = m.run_id AND s.n = m.n"
					    " WHERE m.run_id = (SELECT max(id) FROM runs) ORDER BY m.n",
					    -1, &st, NULL), SQLITE_OK);
	memset(m, 0, sizeof(*m) * (size_t)max);
	while (sqlite3_step(st) == SQLITE_ROW) {
		int i = sqlite3_column_int(st, 0) - 1;
		int ch = h_fix_channel(fx, (const char *)sqlite3_column_text(st, 3));
		double ph = sqlite3_column_double(st, 5) * M_PI / 180;

		assert_true(i >= 0 && i < max && ch >= 0);
		m[i].f = sqlite3_column_double(st, 1);
		m[i].zeta = sqlite3_column_double(st, 2);
		m[i].shape[ch] = sqlite3_column_double(st, 4) * cexp(I * ph);
		n = i + 1 > n ? i + 1 : n;
	}
	sqlite3_finalize(st);
	sqlite3_close(db);
	return n;
}

/* Is truth mode t shown: a residue on some channel, the fixture says visible? */
static int shown(const struct h_fix *fx, const struct h_mode *t)
{
	for (int c = 0; c < fx->nch; c++)
		if (t->visible[c])
			return 1;
	return 0;
}

static void check_modes(struct ctx *c, const char *name)
{
	struct h_fix fx;
	struct fitted m[64];
	int n, spurious = 0;

	h_fix_load(&fx, name);
	unlink(c->db);
	assert_int_equal(h_replay(name, fx.output, c->db, name), 0);
	n = load_modes(c->db, &fx, m, 64);
	printf("    %s: %d modes\n", name, n);
	for (int i = 0; i < n; i++) {
		int match = 0;

		for (int t = 0; t < fx.nm; t++)
			match |= fabs(m[i].f - fx.m[t].f) <= 0.005 * fx.m[t].f;
		spurious += !match;
		printf("      %9.3f Hz  zeta %.5f%s\n", m[i].f, m[i].zeta, match ? "" : "  (spurious)");
	}
	for (int t = 0; t < fx.nm; t++) {
		const struct h_mode *tm = &fx.m[t];
		int found = -1;

		if (!shown(&fx, tm) || tm->f < BAND_LO || tm->f > BAND_HI)
			continue;
		for (int i = 0; i < n; i++)
			if (fabs(m[i].f - tm->f) <= 0.001 * tm->f)
				found = i;
		if (found < 0)
			fail_msg("%s: mode %s at %.1f Hz not fitted within 0.1 %%", name, tm->id, tm->f);
		if (fabs(m[found].zeta - tm->zeta) > 0.1 * tm->zeta)
			fail_msg("%s: mode %s: zeta %.5f, made %.5f", name, tm->id, m[found].zeta, tm->zeta);
	}
	if (10 * spurious > n)
		fail_msg("%s: %d of %d fitted modes spurious", name, spurious, n);
}

/* The modal fixtures' pair: axial / radial as the residues were made, +1 then -1. */
static void check_pair(struct ctx *c, const char *name)
{
	struct h_fix fx;
	struct fitted m[64];
	int n, rad, ax;

	h_fix_load(&fx, name);
	n = load_modes(c->db, &fx, m, 64);
	rad = h_fix_channel(&fx, "radial");
	ax = h_fix_channel(&fx, "axial");
	for (int t = 0; t < fx.nm; t++) {
		double want;

		if (strncmp(fx.m[t].id, "pair", 4) != 0)
			continue;
		want = fx.m[t].res[ax] / fx.m[t].res[rad];
		for (int i = 0; i < n; i++)
			if (fabs(m[i].f - fx.m[t].f) <= 0.001 * fx.m[t].f) {
				double complex q = m[i].shape[ax] / m[i].shape[rad];

				if (cabs(q - want) > 0.05)
					fail_msg("%s: %s: axial/radial %.3f%+.3fi, made %.3f", name, fx.m[t].id,
						 creal(q), cimag(q), want);
			}
	}
}

static void test_modal_no_hammer(void **s)
{
	check_modes(*s, "modal_2acc_51k2");
	check_pair(*s, "modal_2acc_51k2");
}

static void test_modal_hammer(void **s)
{
	check_modes(*s, "modal_hammer_25k6");
	check_pair(*s, "modal_hammer_25k6");
}

static void test_earlier_fixtures(void **s)
{
	static const char *const names[] = {
		"wheel_2acc_51k2", "wheel_hammer_25k6", "wheel_hammer_float_51k2",
		"wheel_noisy_2acc_25k6", "wheel_model_offsets", "wheel_wear_2",
		"wheel_rebound_2acc_51k2", "wheel_rebound_hammer_51k2",
	};

	for (size_t i = 0; i < sizeof(names) / sizeof(names[0]); i++)
		check_modes(*s, names[i]);
}

static double json_num(sqlite3 *db, const char *json, const char *path)
{
	sqlite3_stmt *st;
	double v;

	assert_int_equal(sqlite3_prepare_v2(db, "SELECT json_extract(?, ?)", -1, &st, NULL), SQLITE_OK);
	sqlite3_bind_text(st, 1, json, -1, SQLITE_STATIC);
	sqlite3_bind_text(st, 2, path, -1, SQLITE_STATIC);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	if (sqlite3_column_type(st, 0) == SQLITE_NULL)
		fail_msg("no %s in the JSON", path);
	v = sqlite3_column_double(st, 0);
	sqlite3_finalize(st);
	return v;
}

/* impactctl modes: JSON (the contract), CSV and the table say what the store holds. */
static void test_cli_modes(void **s)
{
	struct ctx *c = *s;
	char exe[512], out[600], err[600], path[64], *text;
	char *args[] = { exe, "--db", c->db, "modes", "1", NULL, NULL };
	struct h_fix fx;
	struct fitted m[64];
	sqlite3 *db;
	int n, lines = 0;

	snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
	snprintf(out, sizeof(out), "%s/modes.out", c->dir);
	snprintf(err, sizeof(err), "%s/modes.err", c->dir);
	h_fix_load(&fx, "wheel_2acc_51k2");
	unlink(c->db);
	assert_int_equal(h_replay("wheel_2acc_51k2", fx.output, c->db, "W-MODES"), 0);
	n = load_modes(c->db, &fx, m, 64);
	assert_true(n >= 10);

	args[5] = "--json";
	assert_int_equal(h_run(args, out, err), 0);
	text = h_slurp(out);
	assert_int_equal(sqlite3_open(":memory:", &db), SQLITE_OK);
	assert_int_equal((int)json_num(db, text, "$[#-1].n"), n);
	for (int i = 0; i < n; i++) {
		int rad = h_fix_channel(&fx, "radial");
		double mag, ph;

		snprintf(path, sizeof(path), "$[%d].frequency_hz", i);
		assert_true(fabs(json_num(db, text, path) - m[i].f) < 1e-6 * m[i].f);
		snprintf(path, sizeof(path), "$[%d].damping_ratio", i);
		assert_true(fabs(json_num(db, text, path) - m[i].zeta) < 1e-6 * m[i].zeta);
		snprintf(path, sizeof(path), "$[%d].shape.radial.magnitude", i);
		mag = json_num(db, text, path);
		snprintf(path, sizeof(path), "$[%d].shape.radial.phase_deg", i);
		ph = json_num(db, text, path);
		assert_true(cabs(mag * cexp(I * ph * M_PI / 180) - m[i].shape[rad]) < 1e-6);
		snprintf(path, sizeof(path), "$[%d].quality", i);
		assert_true(json_num(db, text, path) >= 0 && json_num(db, text, path) <= 1);
	}
	sqlite3_close(db);
	free(text);

	args[5] = "--csv";	/* a header, then a row per mode and channel */
	assert_int_equal(h_run(args, out, err), 0);
	text = h_slurp(out);
	assert_non_null(strstr(text, "n,frequency_hz,damping_ratio,quality,stable_orders,source,channel,"
				     "magnitude,phase_deg\n"));
	for (char *p = text; (p = strchr(p, '\n')) != NULL; p++)
		lines++;
	assert_int_equal(lines, 1 + 2 * n);
	free(text);

	args[5] = NULL;		/* the table ends with each channel's fit */
	assert_int_equal(h_run(args, out, err), 0);
	text = h_slurp(out);
	assert_non_null(strstr(text, "fit (1 - |data - model|^2 / |data|^2):  radial 0.99"));
	free(text);

	args[4] = "9";		/* no such run */
	assert_int_equal(h_run(args, out, err), 1);
	text = h_slurp(err);
	assert_non_null(strstr(text, "no run 9"));
	free(text);
}

/*
 * The measured recording ../shared/realdata/pyfrf-5hits (a hammer and one
 * accelerometer, 25.6 kHz, lines about 1 Hz apart, zeta about 0.0002 to
 * 0.0014): its reference peaks (810.3, 899.9, 2640.3, 3668.9, 3689.5 and
 * 4127.6 Hz, from a scipy H1 zero-padded x8) are all fitted, within 0.3 %,
 * each with a damping value. Skipped without ../shared.
 */
static void test_measured_pyfrf(void **s)
{
	static const double want[] = { 810.3, 899.9, 2640.3, 3668.9, 3689.5, 4127.6 };
	struct ctx *c = *s;
	char file[1024], conf[1024], exe[512];
	char *argv[] = { exe, "--replay", file, "--config", conf, "--db", c->db, NULL };
	sqlite3 *db;
	sqlite3_stmt *st;

	snprintf(file, sizeof(file), "%s/realdata/pyfrf-5hits/pyfrf_5hits_force_response_25600Hz_pcm24.flac",
		 SHARED_DIR);
	if (!h_exists(file)) {
		printf("    %s absent: skipped\n", file);
		skip();
	}
	snprintf(conf, sizeof(conf), "%s/pyfrf_5hits_flac.conf", FIXTURE_DIR);
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	unlink(c->db);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	assert_int_equal(sqlite3_open_v2(c->db, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	assert_int_equal(sqlite3_prepare_v2(db, "SELECT frequency_hz, damping_ratio FROM modes WHERE run_id = 1"
					    " AND abs(frequency_hz - ?1) < 0.003 * ?1", -1, &st, NULL), SQLITE_OK);
	for (size_t i = 0; i < sizeof(want) / sizeof(want[0]); i++) {
		int found = 0;

		sqlite3_reset(st);
		sqlite3_bind_double(st, 1, want[i]);
		while (sqlite3_step(st) == SQLITE_ROW) {
			printf("    %.1f Hz: fitted %.2f Hz, zeta %.5f\n", want[i], sqlite3_column_double(st, 0),
			       sqlite3_column_double(st, 1));
			found += sqlite3_column_double(st, 1) > 0 && sqlite3_column_double(st, 1) < 0.01;
		}
		if (found != 1)
			fail_msg("the measured mode at %.1f Hz: %d fitted modes within 0.3 %%", want[i], found);
	}
	sqlite3_finalize(st);
	sqlite3_close(db);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_modal_no_hammer),
		cmocka_unit_test(test_modal_hammer),
		cmocka_unit_test(test_earlier_fixtures),
		cmocka_unit_test(test_cli_modes),
		cmocka_unit_test(test_measured_pyfrf),
	};

	return cmocka_run_group_tests_name("modes", tests, setup, teardown);
}
