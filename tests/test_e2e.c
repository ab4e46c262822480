/*
 * test_e2e.c - the whole pipeline through build/impactd --replay, checked
 * against the truth of each generated fixture (fixtures/NAME.fix), read
 * back from the database with plain SQL.
 *
 * For every fixture: every verdict matches the truth (the modal fixtures,
 * whose clean hits include a mode damped at 5 %, for their verdicts alone);
 * every visible mode is
 * found within max(0.3 %, one bin); at most 20 % of the listed peaks are
 * spurious; most antiresonances of the analytic response are found. Also:
 * replay is bit-identical from run to run, and the measured recording in
 * ../shared/realdata matches its reference peak list.
 */
#include "harness.h"

#include <complex.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

struct ctx {
	const char *dir;
	char db[512];
};

static int setup(void **state)
{
	static struct ctx c;

	c.dir = h_tmpdir();
	snprintf(c.db, sizeof(c.db), "%s/e2e.db", c.dir);
	*state = &c;
	return 0;
}

static int teardown(void **state)
{
	struct ctx *c = *state;

	h_rmdir(c->dir);
	return 0;
}

/* Replay a generated fixture into db; returns the exit status. */
static int replay(const char *name, const char *file, const char *db, const char *out)
{
	char path[1024], conf[1024], exe[512];
	char *argv[] = { exe, "--replay", path, "--config", conf, "--db", (char *)db,
			 "--wheel", (char *)name, NULL };

	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(path, sizeof(path), "%s/%s", GEN_DIR, file);
	snprintf(conf, sizeof(conf), "%s/%s.conf", FIXTURE_DIR, name);
	return h_run(argv, out, NULL);
}

static sqlite3 *open_db(const char *path)
{
	sqlite3 *db;

	if (sqlite3_open_v2(path, &db, SQLITE_OPEN_READONLY, NULL) != SQLITE_OK)
		fail_msg("cannot open %s", path);
	return db;
}

static sqlite3_stmt *q(sqlite3 *db, const char *sql)
{
	sqlite3_stmt *st;

	if (sqlite3_prepare_v2(db, sql, -1, &st, NULL) != SQLITE_OK)
		fail_msg("%s: %s", sql, sqlite3_errmsg(db));
	return st;
}

static int64_t last_run(sqlite3 *db)
{
	sqlite3_stmt *st = q(db, "SELECT max(id) FROM runs");
	int64_t id;

	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	id = sqlite3_column_int64(st, 0);
	sqlite3_finalize(st);
	return id;
}

/* ---- verdicts -------------------------------------------------------- */

static void check_verdicts(sqlite3 *db, int64_t run, const struct h_fix *f)
{
	sqlite3_stmt *st = q(db, "SELECT time_s, status, ifnull(reason, '') FROM hits"
				 " WHERE run_id = ? ORDER BY idx");
	int matched[H_MAXH] = { 0 }, stored = 0, expected = 0;

	for (int i = 0; i < f->nh; i++)
		expected += strcmp(f->h[i].expect, "below") != 0;
	sqlite3_bind_int64(st, 1, run);
	while (sqlite3_step(st) == SQLITE_ROW) {
		double t = sqlite3_column_double(st, 0);
		const char *status = (const char *)sqlite3_column_text(st, 1);
		const char *reason = (const char *)sqlite3_column_text(st, 2);
		const char *verdict = strcmp(status, "accepted") == 0 ? "accepted" : reason;
		int hit = -1;

		stored++;
		for (int i = 0; i < f->nh; i++)
			if (fabs(f->h[i].t - t) < 0.005)
				hit = i;
		if (hit < 0)
			fail_msg("%s: a hit at %.4f s that the fixture does not have", f->output, t);
		if (strcmp(f->h[hit].expect, "below") == 0)
			fail_msg("%s: the tap below the trigger level at %.3f s was detected",
				 f->output, f->h[hit].t);
		if (strcmp(f->h[hit].expect, verdict) != 0)
			fail_msg("%s: hit at %.3f s is %s, expected %s", f->output, t, verdict,
				 f->h[hit].expect);
		if (matched[hit]++)
			fail_msg("%s: hit at %.3f s detected twice", f->output, f->h[hit].t);
	}
	sqlite3_finalize(st);
	assert_int_equal(stored, expected);
}

/* ---- modes, spurious peaks, antiresonances ---------------------------- */

struct listed {
	int n;
	double f[512];
	int anti[512];
	double zeta[512];	/* NaN when null */
};

static void list_peaks(sqlite3 *db, int64_t run, const char *ch, struct listed *l)
{
	sqlite3_stmt *st = q(db, "SELECT frequency_hz, kind = 'antiresonance', damping_ratio FROM peaks"
				 " WHERE run_id = ? AND channel = ? ORDER BY frequency_hz");

	l->n = 0;
	sqlite3_bind_int64(st, 1, run);
	sqlite3_bind_text(st, 2, ch, -1, SQLITE_STATIC);
	while (sqlite3_step(st) == SQLITE_ROW && l->n < 512) {
		l->f[l->n] = sqlite3_column_double(st, 0);
		l->zeta[l->n] = sqlite3_column_type(st, 2) == SQLITE_NULL ? NAN : sqlite3_column_double(st, 2);
		l->anti[l->n++] = sqlite3_column_int(st, 1);
	}
	sqlite3_finalize(st);
}

/*
 * The analytic amplitude spectrum of channel c at f [Hz] for a hit of peak
 * force F0 [N]: |F0 P(f) H(f)|, with H the accelerance of the modes and P
 * the transform of the unit half-sine pulse [s]: (m/s^2)/Hz. With frf set,
 * |H(f)| alone: what the peak search sees with a hammer.
 */
static double analytic(const struct h_fix *fx, int c, double f, double F0, int frf)
{
	double w = 2 * M_PI * f, T = fx->h[0].width;
	double complex h = 0, P;

	for (int m = 0; m < fx->nm; m++) {
		double w0 = 2 * M_PI * fx->m[m].f;

		h += -w * w * fx->m[m].res[c] / (w0 * w0 - w * w + 2 * I * fx->m[m].zeta * w0 * w);
	}
	P = M_PI * T * (1 + cexp(-I * w * T)) / (M_PI * M_PI - w * w * T * T);
	return frf ? cabs(h) : cabs(F0 * P * h);
}

/*
 * The level white noise of the fixture's noise_v puts into that spectrum:
 * sigma * sqrt(sum w^2) / fs, for the exponential window of decay a [1/s]
 * over `block` frames (the pretrigger's few unity samples neglected).
 */
static double noise_level(const struct h_fix *fx, int c, double a, long block)
{
	double sigma = fx->noise_v * 1000.0 * 9.80665 / fx->sens[c];	/* m/s^2 */
	double q = exp(-2 * a / fx->rate);
	double sumw2 = a > 0 ? (1 - pow(q, (double)block)) / (1 - q) : (double)block;

	return sigma * sqrt(sumw2) / fx->rate;
}

static void check_peaks(sqlite3 *db, int64_t run, const struct h_fix *fx, double df, double decay,
			long block, int frf)
{
	double F0 = 0;
	int nacc = 0;

	for (int i = 0; i < fx->nh; i++)
		if (strcmp(fx->h[i].expect, "accepted") == 0) {
			F0 += fx->h[i].force;
			nacc++;
		}
	F0 /= nacc;

	int need = 0, found_modes = 0, anti_truth = 0, anti_found = 0, zeta_n = 0;
	int spurious_all = 0, listed_all = 0;
	double zeta_worst = 0;

	for (int c = 0; c < fx->nch; c++) {
		double floor_ = 0;

		struct listed l;
		int npk = 0, spurious = 0, vis[H_MAXM], nv = 0;

		if (fx->force[c])
			continue;
		floor_ = noise_level(fx, c, decay, block);
		list_peaks(db, run, fx->ch[c], &l);
		for (int m = 0; m < fx->nm; m++) {
			double tol = fmax(0.003 * fx->m[m].f, df), best = INFINITY;
			int at = 0;

			if (!fx->m[m].visible[c])
				continue;
			vis[nv++] = m;
			need++;
			for (int i = 0; i < l.n; i++)
				if (!l.anti[i] && fabs(l.f[i] - fx->m[m].f) < best) {
					best = fabs(l.f[i] - fx->m[m].f);
					at = i;
				}
			if (best <= tol) {
				found_modes++;
				/* damping, corrected for the window: within 25 % where resolved */
				if (!isnan(l.zeta[at])) {
					double err = fabs(l.zeta[at] - fx->m[m].zeta) / fx->m[m].zeta;

					zeta_n++;
					zeta_worst = fmax(zeta_worst, err);
					if (err > 0.25)
						fail_msg("%s [%s]: mode %s damping %.5f, true %.5f", fx->output,
							 fx->ch[c], fx->m[m].id, l.zeta[at], fx->m[m].zeta);
				}
			}
			else
				fail_msg("%s [%s]: mode %s at %.1f Hz not found (nearest peak %.2f Hz away)",
					 fx->output, fx->ch[c], fx->m[m].id, fx->m[m].f, best);
		}
		for (int i = 0; i < l.n; i++) {
			int explained = 0;

			if (l.anti[i])
				continue;
			npk++;
			for (int m = 0; m < fx->nm; m++)
				explained |= fabs(l.f[i] - fx->m[m].f) <= fmax(0.003 * fx->m[m].f, df);
			spurious += !explained;
		}
		if (spurious * 5 > npk)
			fail_msg("%s [%s]: %d of %d peaks are spurious", fx->output, fx->ch[c], spurious, npk);
		spurious_all += spurious;
		listed_all += npk;

		/* antiresonances: the analytic minimum between neighbouring visible modes */
		for (int a = 0; a + 1 < nv; a++) {
			double f1 = fx->m[vis[a]].f, f2 = fx->m[vis[a + 1]].f, fmin_ = 0, vmin = INFINITY;
			double top, fa, fb;

			if (f2 < f1) {
				double t = f1;
				f1 = f2;
				f2 = t;
			}
			for (double f = f1 + 0.5; f < f2 - 0.5; f += 0.05) {
				double v = analytic(fx, c, f, F0, frf);

				if (v < vmin) {
					vmin = v;
					fmin_ = f;
				}
			}
			top = fmin(analytic(fx, c, f1, F0, frf), analytic(fx, c, f2, F0, frf));
			if (20 * log10(top / vmin) < 12)
				continue;	/* no real antiresonance there */
			/* observable: the response there stands 10 dB above the noise */
			if (analytic(fx, c, fmin_, F0, 0) < floor_ * pow(10, 10 / 20.0))
				continue;
			/*
			 * Where the level stays within 1 dB of the minimum, averaging and
			 * noise can put the measured minimum anywhere: a flat valley is
			 * located only that well, a sharp zero much better.
			 */
			fa = fb = fmin_;
			while (fa > f1 && analytic(fx, c, fa, F0, frf) <= vmin * pow(10, 1 / 20.0))
				fa -= 0.05;
			while (fb < f2 && analytic(fx, c, fb, F0, frf) <= vmin * pow(10, 1 / 20.0))
				fb += 0.05;
			anti_truth++;
			{
				int hit = 0;
				double tol = fmax(0.01 * fmin_, 2 * df);

				for (int i = 0; i < l.n; i++)
					if (l.anti[i] && l.f[i] >= fa - tol && l.f[i] <= fb + tol)
						hit = 1;
				anti_found += hit;
				if (!hit)
					printf("    %s [%s]: antiresonance at %.1f Hz (within 1 dB over"
					       " %.1f-%.1f Hz) not found\n", fx->output, fx->ch[c], fmin_,
					       fa, fb);
			}
		}
	}
	assert_int_equal(found_modes, need);
	if (anti_truth > 0 && 3 * anti_found < 2 * anti_truth)
		fail_msg("%s: only %d of %d antiresonances found", fx->output, anti_found, anti_truth);
	printf("    %s: %d/%d modes, %d/%d spurious, %d/%d antiresonances, %d damping ratios"
	       " (worst %.0f %%)\n", fx->output, found_modes, need, spurious_all, listed_all,
	       anti_found, anti_truth, zeta_n, 100 * zeta_worst);
}

static void check_fixture(struct ctx *c, const char *name)
{
	struct h_fix fx;
	char out[600];
	sqlite3 *db;
	sqlite3_stmt *st;
	int64_t run;
	double df, decay;
	long block;
	int frf;

	h_fix_load(&fx, name);
	snprintf(out, sizeof(out), "%s/%s.out", c->dir, name);
	assert_int_equal(replay(name, fx.output, c->db, out), 0);
	db = open_db(c->db);
	run = last_run(db);
	st = q(db, "SELECT sample_rate / block, exp_decay_per_s, block, (SELECT count(*) FROM channels"
		   " WHERE run_id = runs.id AND kind = 'force') FROM runs WHERE id = ?");
	sqlite3_bind_int64(st, 1, run);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	df = sqlite3_column_double(st, 0);
	decay = sqlite3_column_double(st, 1);
	block = sqlite3_column_int(st, 2);
	frf = sqlite3_column_int(st, 3);
	sqlite3_finalize(st);
	check_verdicts(db, run, &fx);
	check_peaks(db, run, &fx, df, decay, block, frf);
	sqlite3_close(db);
}

/* The modal fixtures' clean hits (a mode damped at 5 % among them): every verdict exact. */
static void check_verdicts_of(struct ctx *c, const char *name)
{
	struct h_fix fx;
	sqlite3 *db;

	h_fix_load(&fx, name);
	assert_int_equal(replay(name, fx.output, c->db, NULL), 0);
	db = open_db(c->db);
	check_verdicts(db, last_run(db), &fx);
	sqlite3_close(db);
}

static void test_fixture_modal_verdicts(void **s)
{
	check_verdicts_of(*s, "modal_2acc_51k2");
	check_verdicts_of(*s, "modal_hammer_25k6");
}

static void test_fixture_2acc_51k2(void **s) { check_fixture(*s, "wheel_2acc_51k2"); }
static void test_fixture_hammer_25k6(void **s) { check_fixture(*s, "wheel_hammer_25k6"); }
static void test_fixture_hammer_float(void **s) { check_fixture(*s, "wheel_hammer_float_51k2"); }
static void test_fixture_noisy(void **s) { check_fixture(*s, "wheel_noisy_2acc_25k6"); }
static void test_fixture_model_offsets(void **s) { check_fixture(*s, "wheel_model_offsets"); }
static void test_fixture_wear(void **s) { check_fixture(*s, "wheel_wear_2"); }

/*
 * Rebounds 1 to 4 ms after the first contact, with and without a force
 * channel: every verdict exact (check_fixture), and each double hit's
 * stored delay is its rebound's (peak to peak with a hammer; from the
 * responses, start to start), within a contact and two frames.
 */
static void check_rebounds(struct ctx *c, const char *name)
{
	struct h_fix fx;
	sqlite3 *db;
	sqlite3_stmt *q;
	int64_t run;
	int doubles = 0;

	check_fixture(c, name);
	h_fix_load(&fx, name);
	assert_int_equal(sqlite3_open_v2(c->db, &db, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	run = h_sql_int(c->db, "SELECT max(id) FROM runs");
	assert_int_equal(sqlite3_prepare_v2(db, "SELECT time_s, second_hit_ms, double_hit_score FROM hits"
					    " WHERE run_id = ? AND reason = 'double_hit' ORDER BY idx", -1,
					    &q, NULL), SQLITE_OK);
	sqlite3_bind_int64(q, 1, run);
	while (sqlite3_step(q) == SQLITE_ROW) {
		double t = sqlite3_column_double(q, 0), ms = sqlite3_column_double(q, 1);
		const struct h_hit *h = NULL;

		for (int i = 0; i < fx.nh; i++)
			if (fabs(fx.h[i].t - t) < 0.01)
				h = &fx.h[i];
		assert_non_null(h);
		assert_true(h->second_delay > 0);
		if (fabs(ms - h->second_delay * 1e3) > h->width * 1e3 + 2e3 / fx.rate)
			fail_msg("%s: the double hit at %.3f s is stored at %.3f ms, its rebound came %.3f ms"
				 " after", name, t, ms, h->second_delay * 1e3);
		assert_true(sqlite3_column_double(q, 2) > 1.0);	/* the decision's statistic */
		doubles++;
	}
	sqlite3_finalize(q);
	/* every clean hit's statistic is stored too, below 1 */
	assert_int_equal(h_sql_int(c->db, "SELECT count(*) FROM hits WHERE run_id = (SELECT max(id) FROM runs)"
				   " AND status = 'accepted' AND NOT double_hit_score < 1"), 0);
	sqlite3_close(db);
	assert_int_equal(doubles, 5);
}

static void test_fixture_rebounds(void **s) { check_rebounds(*s, "wheel_rebound_2acc_51k2"); }
static void test_fixture_rebounds_hammer(void **s) { check_rebounds(*s, "wheel_rebound_hammer_51k2"); }

/* ---- determinism ------------------------------------------------------- */

/* Every stored number of run a equals run b's, bit for bit. */
static void test_replay_is_bit_identical(void **state)
{
	struct ctx *c = *state;
	static const char *const sql[] = {
		"SELECT channel, quantity, frequency_hz, magnitude, phase_deg, coherence"
		" FROM spectrum_lines WHERE run_id = ? ORDER BY channel, quantity, frequency_hz",
		"SELECT channel, kind, frequency_hz, level_db, damping_ratio, coherence"
		" FROM peaks WHERE run_id = ? ORDER BY channel, frequency_hz",
		"SELECT idx, sample_index, time_s, status, reason, double_hit_ratio"
		" FROM hits WHERE run_id = ? ORDER BY idx",
	};
	sqlite3 *db;
	int64_t b;
	long rows = 0;

	assert_int_equal(replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", c->db, NULL), 0);
	assert_int_equal(replay("wheel_hammer_25k6", "wheel_hammer_25k6.wav", c->db, NULL), 0);
	db = open_db(c->db);
	b = last_run(db);
	for (size_t i = 0; i < sizeof(sql) / sizeof(sql[0]); i++)
		rows += h_same_rows(c->db, sql[i], b - 1, b);
	assert_true(rows > 10000);
	sqlite3_close(db);
}

/* ---- measured data ------------------------------------------------------ */

static void check_realdata(struct ctx *c, const char *file, const char *conf)
{
	static const double ref[] = { 810.3, 899.9, 2640.3, 3668.9, 3689.5, 4127.6, 5969 };
	char path[1024], cfg[1024], exe[512];
	char *argv[] = { exe, "--replay", path, "--config", cfg, "--db", c->db, NULL };
	struct listed l;
	sqlite3 *db;
	double df = 25600.0 / 24576;

	snprintf(path, sizeof(path), "%s/realdata/pyfrf-5hits/%s", SHARED_DIR, file);
	if (!h_exists(path)) {
		printf("    %s absent: skipped\n", path);
		skip();
	}
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(cfg, sizeof(cfg), "%s/%s", FIXTURE_DIR, conf);
	assert_int_equal(h_run(argv, NULL, NULL), 0);
	db = open_db(c->db);
	list_peaks(db, last_run(db), "response", &l);
	for (size_t i = 0; i < sizeof(ref) / sizeof(ref[0]); i++) {
		double best = INFINITY;

		for (int k = 0; k < l.n; k++)
			if (!l.anti[k] && fabs(l.f[k] - ref[i]) < best)
				best = fabs(l.f[k] - ref[i]);
		if (best > fmax(0.003 * ref[i], df))
			fail_msg("%s: reference peak %.1f Hz not found (nearest %.2f Hz away)", file,
				 ref[i], best);
	}
	sqlite3_close(db);
}

static void test_realdata_flac(void **s)
{
	check_realdata(*s, "pyfrf_5hits_force_response_25600Hz_pcm24.flac", "pyfrf_5hits_flac.conf");
}

static void test_realdata_float_wav(void **s)
{
	check_realdata(*s, "pyfrf_5hits_force_response_25600Hz_f32.wav", "pyfrf_5hits_wav.conf");
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_setup_teardown(test_fixture_modal_verdicts, setup, teardown),
		cmocka_unit_test_setup_teardown(test_fixture_2acc_51k2, setup, teardown),
		cmocka_unit_test_setup_teardown(test_fixture_hammer_25k6, setup, teardown),
		cmocka_unit_test_setup_teardown(test_fixture_hammer_float, setup, teardown),
		cmocka_unit_test_setup_teardown(test_fixture_noisy, setup, teardown),
		cmocka_unit_test_setup_teardown(test_fixture_model_offsets, setup, teardown),
		cmocka_unit_test_setup_teardown(test_fixture_wear, setup, teardown),
		cmocka_unit_test_setup_teardown(test_fixture_rebounds, setup, teardown),
		cmocka_unit_test_setup_teardown(test_fixture_rebounds_hammer, setup, teardown),
		cmocka_unit_test_setup_teardown(test_replay_is_bit_identical, setup, teardown),
		cmocka_unit_test_setup_teardown(test_realdata_flac, setup, teardown),
		cmocka_unit_test_setup_teardown(test_realdata_float_wav, setup, teardown),
	};

	return cmocka_run_group_tests_name("e2e", tests, NULL, NULL);
}
