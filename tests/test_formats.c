/*
 * test_formats.c - the replay driver reads every format it claims: the same
 * recording written as WAV PCM 16/24/32, float and double, W64, RF64 and
 * FLAC replays to the same verdicts and the same peaks; a file decoded on
 * two threads gives the frames and the runs of one decoder, bit for bit,
 * and fails the same way when it is cut short; and random
 * configuration text never crashes the parser (it loads or says why).
 */
#include "harness.h"

#include "cfg.h"
#include "drv.h"

#include <errno.h>
#include <sndfile.h>
#include <sqlite3.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

static const char *dir;

static int setup(void **state)
{
	(void)state;
	dir = h_tmpdir();
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	h_rmdir(dir);
	return 0;
}

/* Copy src into a new file of format fmt (libsndfile converts). */
static void transcode(const char *src, const char *dst, int fmt)
{
	SF_INFO in = { 0 }, out;
	SNDFILE *a = sf_open(src, SFM_READ, &in), *b;
	double buf[4096 * 3];
	sf_count_t n;

	assert_non_null(a);
	out = in;
	out.format = fmt;
	b = sf_open(dst, SFM_WRITE, &out);
	if (b == NULL)
		fail_msg("%s: %s", dst, sf_strerror(NULL));
	/* PCM <-> PCM through doubles keeps the integer values; float files hold volts */
	if ((fmt & SF_FORMAT_SUBMASK) == SF_FORMAT_FLOAT || (fmt & SF_FORMAT_SUBMASK) == SF_FORMAT_DOUBLE) {
		while ((n = sf_readf_double(a, buf, 4096)) > 0) {
			for (sf_count_t i = 0; i < n * in.channels; i++)
				buf[i] *= 5.0;	/* PCM full scale is 5 V: write volts */
			sf_writef_double(b, buf, n);
		}
	} else {
		sf_command(b, SFC_SET_CLIPPING, NULL, SF_TRUE);
		while ((n = sf_readf_double(a, buf, 4096)) > 0)
			sf_writef_double(b, buf, n);
	}
	sf_close(a);
	sf_close(b);
}

/* The last run's peak frequencies, and its verdicts as "ok,double_hit,..." in verdicts [size: 512]. */
static void run_peaks(const char *db, double *f, int *n, char *verdicts)
{
	sqlite3 *d;
	sqlite3_stmt *st;

	*n = 0;
	assert_int_equal(sqlite3_open_v2(db, &d, SQLITE_OPEN_READONLY, NULL), SQLITE_OK);
	sqlite3_prepare_v2(d, "SELECT frequency_hz FROM peaks WHERE run_id = (SELECT max(id) FROM runs)"
			      " AND kind = 'peak' ORDER BY channel, frequency_hz", -1, &st, NULL);
	while (sqlite3_step(st) == SQLITE_ROW && *n < 64)
		f[(*n)++] = sqlite3_column_double(st, 0);
	sqlite3_finalize(st);
	sqlite3_prepare_v2(d, "SELECT group_concat(ifnull(reason, 'ok')) FROM hits WHERE run_id ="
			      " (SELECT max(id) FROM runs)", -1, &st, NULL);
	assert_int_equal(sqlite3_step(st), SQLITE_ROW);
	snprintf(verdicts, 512, "%s", (const char *)sqlite3_column_text(st, 0));
	sqlite3_finalize(st);
	sqlite3_close(d);
}

static void test_formats_agree(void **s)
{
	static const struct { const char *ext; int fmt; } fmts[] = {
		{ "pcm16.wav", SF_FORMAT_WAV | SF_FORMAT_PCM_16 },
		{ "pcm24.wav", SF_FORMAT_WAV | SF_FORMAT_PCM_24 },
		{ "pcm32.wav", SF_FORMAT_WAV | SF_FORMAT_PCM_32 },
		{ "float.wav", SF_FORMAT_WAV | SF_FORMAT_FLOAT },
		{ "double.wav", SF_FORMAT_WAV | SF_FORMAT_DOUBLE },
		{ "pcm24.w64", SF_FORMAT_W64 | SF_FORMAT_PCM_24 },
		{ "pcm24.rf64", SF_FORMAT_RF64 | SF_FORMAT_PCM_24 },
		{ "pcm24.flac", SF_FORMAT_FLAC | SF_FORMAT_PCM_24 },
	};
	char src[1024], ref_db[600], v0[512], v[512];
	double f0[64], f[64];
	int n0, n;

	(void)s;
	snprintf(src, sizeof(src), "%s/wheel_wear_0.flac", GEN_DIR);
	snprintf(ref_db, sizeof(ref_db), "%s/ref.db", dir);
	assert_int_equal(h_replay("wheel_wear_0", "wheel_wear_0.flac", ref_db, NULL), 0);
	run_peaks(ref_db, f0, &n0, v0);
	assert_true(n0 >= 12);
	for (size_t i = 0; i < sizeof(fmts) / sizeof(fmts[0]); i++) {
		char file[600], db[600], exe[512], conf[1024];
		char *argv[] = { exe, "--replay", file, "--config", conf, "--db", db, NULL };

		snprintf(file, sizeof(file), "%s/rec.%s", dir, fmts[i].ext);
		snprintf(db, sizeof(db), "%s/%s.db", dir, fmts[i].ext);
		snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
		snprintf(conf, sizeof(conf), "%s/wheel_wear_0.conf", FIXTURE_DIR);
		transcode(src, file, fmts[i].fmt);
		if (h_run(argv, NULL, NULL) != 0)
			fail_msg("%s: replay failed", fmts[i].ext);
		run_peaks(db, f, &n, v);
		assert_string_equal(v, v0);
		if (n != n0)
			fail_msg("%s: %d peaks, the FLAC original %d", fmts[i].ext, n, n0);
		for (int k = 0; k < n; k++)	/* 16 bits lose a little resolution, nothing more */
			assert_near(f[k], f0[k], 0.05 * 25600.0 / 16384);
	}
}

/* Every frame of file through the replay driver, decoders 1 or 2, read max at a time. */
static float *all_frames(const char *conf, const char *file, const char *decoders, size_t max,
			 size_t *frames, size_t *nch)
{
	struct cfg c;
	struct drv *d;
	char set[64];
	float *x = NULL;
	size_t cap = 0, n = 0;
	ssize_t got;

	assert_int_equal(cfg_load(&c, conf), 0);
	snprintf(c.acq.file, sizeof(c.acq.file), "%s", file);
	snprintf(set, sizeof(set), "acquisition.decoders=%s", decoders);
	assert_int_equal(cfg_set(&c, set), 0);
	assert_int_equal(drv_open(&d, &c, false), 0);
	assert_int_equal(drv_start(d), 0);
	*nch = drv_get_channels(d);
	for (;;) {
		if (n + max > cap) {
			cap = 2 * (n + max);
			assert_non_null(x = realloc(x, sizeof(float) * cap * *nch));
		}
		if ((got = drv_read(d, x + n * *nch, max)) == -ENODATA)
			break;
		assert_true(got > 0);
		n += (size_t)got;
	}
	drv_stop(d);
	drv_close(d);
	*frames = n;
	return x;
}

/*
 * Decoded on two threads (chunks of 1 MiB, read back in pieces that do not
 * fall on their edges), a FLAC and a 3-channel WAV give the frames of one
 * decoder, and runs with the same hits, records, spectra, peaks and modes.
 */
static void test_split_equals_single(void **s)
{
	static const struct { const char *name, *file; } f[] = {
		{ "wheel_2acc_51k2", "wheel_2acc_51k2.flac" },
		{ "wheel_rebound_hammer_51k2", "wheel_rebound_hammer_51k2.wav" },
	};
	static const char *const same[] = {
		"SELECT idx, sample_index, time_s, status, reason, double_hit_ratio, second_hit_ms,"
		" double_hit_score FROM hits WHERE run_id = ? ORDER BY idx",
		"SELECT hit_idx, start_frame, data FROM hit_records WHERE run_id = ? ORDER BY hit_idx",
		"SELECT channel, quantity, frequency_hz, magnitude, phase_deg, coherence"
		" FROM spectrum_lines WHERE run_id = ? ORDER BY channel, quantity, frequency_hz",
		"SELECT channel, kind, frequency_hz, level_db, damping_ratio FROM peaks WHERE run_id = ?"
		" ORDER BY channel, frequency_hz",
		"SELECT n, frequency_hz, damping_ratio, mpc FROM modes WHERE run_id = ? ORDER BY n",
	};

	(void)s;
	for (size_t i = 0; i < sizeof(f) / sizeof(f[0]); i++) {
		char conf[1024], file[1024], db[600], exe[512];
		char *one[] = { exe, "--replay", file, "--config", conf, "--db", db, "--set",
				"acquisition.decoders=1", NULL };
		char *two[] = { exe, "--replay", file, "--config", conf, "--db", db, NULL };
		size_t n1, n2, c1, c2;
		float *a, *b;

		snprintf(conf, sizeof(conf), "%s/%s.conf", FIXTURE_DIR, f[i].name);
		snprintf(file, sizeof(file), "%s/%s", GEN_DIR, f[i].file);
		snprintf(db, sizeof(db), "%s/split%zu.db", dir, i);
		snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
		a = all_frames(conf, file, "1", 4096, &n1, &c1);
		b = all_frames(conf, file, "2", 3001, &n2, &c2);
		assert_int_equal(n1, n2);
		assert_int_equal(c1, c2);
		assert_true(n1 > 3 * (1 << 20) / (sizeof(float) * c1));	/* more than 3 chunks */
		assert_memory_equal(a, b, sizeof(float) * n1 * c1);
		free(a);
		free(b);
		assert_int_equal(h_run(one, NULL, NULL), 0);
		assert_int_equal(h_run(two, NULL, NULL), 0);
		assert_true(h_same_rows(db, same[0], 1, 2) >= 8);
		for (size_t q = 1; q < sizeof(same) / sizeof(same[0]); q++)
			assert_true(h_same_rows(db, same[q], 1, 2) > 0);
	}
}

/* A FLAC cut short fails with the same message from one decoder or two, and stores nothing. */
static void test_split_truncated(void **s)
{
	char conf[1024], file[600], db[600], exe[512], err1[600], err2[600], *e1, *e2;
	char *one[] = { exe, "--replay", file, "--config", conf, "--db", db, "--set",
			"acquisition.decoders=1", NULL };
	char *two[] = { exe, "--replay", file, "--config", conf, "--db", db, NULL };
	FILE *in, *out;
	long len;
	static char buf[1 << 16];

	(void)s;
	snprintf(conf, sizeof(conf), "%s/wheel_2acc_51k2.conf", FIXTURE_DIR);
	snprintf(file, sizeof(file), "%s/cut.flac", dir);
	snprintf(db, sizeof(db), "%s/cut.db", dir);
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(err1, sizeof(err1), "%s/cut1.err", dir);
	snprintf(err2, sizeof(err2), "%s/cut2.err", dir);
	snprintf(buf, sizeof(buf), "%s/wheel_2acc_51k2.flac", GEN_DIR);
	assert_non_null(in = fopen(buf, "rb"));
	assert_non_null(out = fopen(file, "wb"));
	fseek(in, 0, SEEK_END);
	len = ftell(in) * 3 / 5;	/* in the middle of the third of five chunks */
	fseek(in, 0, SEEK_SET);
	while (len > 0) {
		size_t n = fread(buf, 1, (size_t)(len < (long)sizeof(buf) ? len : (long)sizeof(buf)), in);

		assert_true(n > 0);
		fwrite(buf, 1, n, out);
		len -= (long)n;
	}
	fclose(in);
	fclose(out);
	assert_true(h_run(one, NULL, err1) != 0);
	assert_true(h_run(two, NULL, err2) != 0);
	e1 = h_slurp(err1);
	e2 = h_slurp(err2);
	assert_non_null(strstr(e1, "cut.flac: truncated or unreadable at frame"));
	assert_string_equal(e1, e2);
	free(e1);
	free(e2);
	assert_false(h_exists(db) && h_sql_int(db, "SELECT count(*) FROM runs") > 0);
}

/* Mutated configuration text: loads, or fails with -EINVAL; never crashes. */
static void test_config_fuzz(void **s)
{
	static const char base[] =
		"[acquisition]\nsample_rate = 25600\nrange_v = 5\n"
		"[channel radial]\nindex = 0\nsensitivity_mv_g = 10\n"
		"[channel force]\nindex = 1\nsensitivity_mv_n = 2.25\n"
		"[trigger]\nlevel = 50\npretrigger = 0.005\n"
		"[analysis]\nblock = 16384\nwindow = exponential\nfmax = 5000\n"
		"[wheel]\nradius = 0.42\nmodes = 6\n";
	static const char junk[] = "[]=#;\n\r\t 0x-+.e9zZ\xff\"'\\";
	char path[600], text[sizeof(base) + 64];
	uint32_t x = 2463534242u;
	int ok = 0, bad = 0;

	(void)s;
	snprintf(path, sizeof(path), "%s/fuzz.conf", dir);
	for (int trial = 0; trial < 400; trial++) {
		static struct cfg c;
		size_t len = sizeof(base) - 1;
		FILE *f;
		int rc;

		memcpy(text, base, sizeof(base));
		for (int m = 0; m < 1 + trial % 6; m++) {	/* a few byte edits */
			x ^= x << 13;
			x ^= x >> 17;
			x ^= x << 5;
			text[x % len] = junk[(x >> 8) % (sizeof(junk) - 1)];
		}
		f = fopen(path, "w");
		fwrite(text, 1, len, f);
		fclose(f);
		h_stderr_begin();
		rc = cfg_load(&c, path);
		h_stderr_end();
		assert_true(rc == 0 || rc == -EINVAL);
		if (rc == 0)
			ok++;
		else
			bad++;
	}
	assert_true(bad > 100);		/* most edits break something, and are reported */
	(void)ok;
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_formats_agree),
		cmocka_unit_test(test_split_equals_single),
		cmocka_unit_test(test_split_truncated),
		cmocka_unit_test(test_config_fuzz),
	};

	return cmocka_run_group_tests_name("formats", tests, setup, teardown);
}
