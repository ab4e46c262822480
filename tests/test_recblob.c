/*
 * test_recblob.c - a hit's record as one blob: lossless for counts and for
 * floats, the counts as small as a FLAC file of them, damage refused.
 *
 * The records are synthesised: decays of two close modes (0.5 % apart)
 * and a third, on a 24-bit noise floor, quantised to counts, then turned
 * into values by the drivers' arithmetic. The size reference is the same
 * counts written by libsndfile as a 24-bit FLAC file, another encoder
 * path.
 */
#include "harness.h"

#include "recblob.h"

#include <errno.h>
#include <math.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define N 8192
#define NCH 3
#define RATE 51200.0

static int32_t counts[NCH][N];
static float rec[NCH * N], back[NCH * N];
static uint8_t blob[RECBLOB_HEADER + NCH * (RECBLOB_ENTRY + 4 * N)];

static float value(int32_t c, const struct recblob_conv *cv)
{
	return (float)(((double)c + cv->offset) * cv->vpc / cv->range) * cv->gain;
}

/* Channel ch's counts: a hit's free decay at amplitude amp (counts) on noise of sigma counts. */
static void synth(int ch, double amp, double sigma, unsigned seed)
{
	static const double f[3] = { 1200.0, 1206.0, 3400.0 }, z[3] = { 0.002, 0.003, 0.01 };

	srand(seed);
	for (int i = 0; i < N; i++) {
		double t = i / RATE, x = 0, u1 = (rand() + 1.0) / (RAND_MAX + 2.0),
		       u2 = (rand() + 1.0) / (RAND_MAX + 2.0);

		for (int m = 0; m < 3; m++)
			x += amp / (m + 1) * exp(-z[m] * 2 * M_PI * f[m] * t) *
			     sin(2 * M_PI * f[m] * t + ch + m);
		x += sigma * sqrt(-2 * log(u1)) * cos(2 * M_PI * u2);
		x = fmin(fmax(round(x), -8388608.0), 8388607.0);
		counts[ch][i] = (int32_t)x;
	}
}

static void to_values(const struct recblob_conv *cv)
{
	for (int ch = 0; ch < NCH; ch++)
		for (int i = 0; i < N; i++)
			rec[ch * N + i] = value(counts[ch][i], &cv[ch]);
}

static void same_bits(const float *a, const float *b, size_t n)
{
	for (size_t i = 0; i < n; i++)
		if (memcmp(&a[i], &b[i], sizeof(float)) != 0)
			fail_msg("value %zu: %.9g encoded, %.9g decoded", i, a[i], b[i]);
}

/* Encode rec, decode it, check bit identity; returns the blob's length. */
static long round_trip(struct recblob *rb, const struct recblob_conv *cv, int want_counts)
{
	struct recblob_info info;
	long len = recblob_encode(rb, rec, cv, blob, sizeof(blob));

	assert_true(len > 0);
	assert_int_equal(recblob_info(blob, (size_t)len, &info), 0);
	assert_int_equal(info.nch, NCH);
	assert_int_equal(info.frames, N);
	assert_int_equal(info.counts, want_counts);
	memset(back, 0xa5, sizeof(back));
	assert_int_equal(recblob_decode(rb, blob, (size_t)len, back), 0);
	same_bits(rec, back, NCH * N);
	return len;
}

/* Bytes of channel ch's counts as a 24-bit mono FLAC file written by libsndfile. */
static long sndfile_flac_bytes(int ch)
{
	char path[600];
	SF_INFO si = { .samplerate = (int)RATE, .channels = 1,
		       .format = SF_FORMAT_FLAC | SF_FORMAT_PCM_24 };
	SNDFILE *sf;
	static int x[N];
	FILE *f;
	long len;

	snprintf(path, sizeof(path), "%s/ch.flac", h_dir);
	assert_non_null(sf = sf_open(path, SFM_WRITE, &si));
	for (int i = 0; i < N; i++)
		x[i] = counts[ch][i] * 256;	/* libsndfile's ints are 32-bit */
	assert_int_equal(sf_write_int(sf, x, N), N);
	sf_close(sf);
	assert_non_null(f = fopen(path, "rb"));
	fseek(f, 0, SEEK_END);
	len = ftell(f);
	fclose(f);
	return len;
}

/* A PCM file's conversion: every channel as counts, and no larger than FLAC files of them. */
static void test_pcm_counts(void **s)
{
	struct recblob *rb;
	struct recblob_conv cv[NCH];
	long len, ref = 0;

	(void)s;
	for (int ch = 0; ch < NCH; ch++) {
		cv[ch] = (struct recblob_conv){ .valid = true, .offset = 0, .vpc = ldexp(1, -23),
						.range = 1, .gain = (float)(5.0 * 9.80665 / 0.1) };
		synth(ch, ch == 2 ? 6e6 : 2e5, ch == 1 ? 40 : 4, 7u + (unsigned)ch);
		ref += sndfile_flac_bytes(ch);
	}
	to_values(cv);
	assert_int_equal(recblob_create(&rb, NCH, N, RATE), 0);
	len = round_trip(rb, cv, NCH);
	print_message("record: %ld bytes (float32 %d), libsndfile FLAC files %ld bytes\n", len,
		      NCH * N * 4, ref);
	assert_true(len <= ref + ref / 20);		/* within 5 % of the FLAC files */
	assert_true(len < NCH * N * 4 / 2);		/* and far below float32 */
	recblob_destroy(rb);
}

/*
 * A device's conversion (an offset, volts per count that are no power of
 * two, the gain of a 10 mV/g sensor): some counts round to one value, and
 * the blob still gives back every value bit for bit. Full scale too.
 */
static void test_device_counts(void **s)
{
	struct recblob *rb;
	struct recblob_conv cv[NCH];
	int merged = 0;

	(void)s;
	for (int ch = 0; ch < NCH; ch++) {
		cv[ch] = (struct recblob_conv){ .valid = true, .offset = -3 + ch, .vpc = 2.98023223876953e-7 * 1.37,
						.range = 5.0, .gain = (float)(5.0 * 9.80665 / 0.01 * (1 + 0.1 * ch)) };
		if (ch == 0) {	/* 1.5 x 2^-23 per count, times 1.9: steps below the product's spacing */
			cv[ch].vpc = 1.5 * 5.0 * ldexp(1, -23);
			cv[ch].gain = 1.9f;
		}
		synth(ch, 7.9e6, 3, 11u + (unsigned)ch);
	}
	counts[0][0] = -8388608;
	counts[0][1] = 8388607;
	to_values(cv);
	for (int i = 1; i < N; i++)
		merged += counts[0][i] != counts[0][i - 1] && rec[i] == rec[i - 1];
	for (int32_t c = 8000000; c < 8001000; c++)	/* the rounding merges neighbours up here */
		merged += value(c, &cv[0]) == value(c + 1, &cv[0]);
	assert_true(merged > 0);
	assert_int_equal(recblob_create(&rb, NCH, N, RATE), 0);
	round_trip(rb, cv, NCH);
	recblob_destroy(rb);
}

/* Values off the count grid, a negative zero, no conversion: kept as float32, exactly. */
static void test_floats_kept(void **s)
{
	struct recblob *rb;
	struct recblob_conv cv[NCH];
	const void *ch[NCH];
	static uint8_t packed[sizeof(blob)];
	long len;

	(void)s;
	for (int c = 0; c < NCH; c++) {
		cv[c] = (struct recblob_conv){ .valid = true, .vpc = ldexp(1, -23), .range = 1, .gain = 49.0f };
		synth(c, 1e5, 4, 3u + (unsigned)c);
	}
	to_values(cv);
	rec[N + 17] = nextafterf(rec[N + 17], 1e9f);	/* channel 1: one value off the grid */
	rec[2 * N + 5] = -0.0f;				/* channel 2: a sign the counts lack */
	assert_int_equal(recblob_create(&rb, NCH, N, RATE), 0);
	round_trip(rb, cv, 1);
	len = round_trip(rb, NULL, 0);
	assert_int_equal(len, RECBLOB_HEADER + NCH * (RECBLOB_ENTRY + 4 * N));
	for (int c = 0; c < NCH; c++)
		ch[c] = rec + c * N;
	assert_int_equal(recblob_pack_floats(ch, NCH, N, packed), (size_t)len);
	assert_memory_equal(packed, blob, (size_t)len);
	recblob_destroy(rb);
}

/* A damaged, cut or foreign blob is refused, never read past its end. */
static void test_damage_refused(void **s)
{
	struct recblob *rb, *other;
	struct recblob_conv cv[NCH];
	struct recblob_info info;
	long len;

	(void)s;
	for (int c = 0; c < NCH; c++) {
		cv[c] = (struct recblob_conv){ .valid = true, .vpc = ldexp(1, -23), .range = 1, .gain = 1.0f };
		synth(c, 3e5, 5, 5u + (unsigned)c);
	}
	to_values(cv);
	assert_int_equal(recblob_create(&rb, NCH, N, RATE), 0);
	assert_int_equal(recblob_create(&other, NCH, N / 2, RATE), 0);
	len = recblob_encode(rb, rec, cv, blob, sizeof(blob));
	assert_true(len > 0);
	assert_int_equal(recblob_decode(other, blob, (size_t)len, back), -EPROTO);	/* shape */
	assert_int_equal(recblob_decode(rb, blob, (size_t)len - 1, back), -EPROTO);	/* cut */
	assert_int_equal(recblob_info("IMR2", 4, &info), -EPROTO);
	blob[RECBLOB_HEADER + NCH * RECBLOB_ENTRY + 200] ^= 0x40;			/* a bit in FLAC */
	assert_int_equal(recblob_decode(rb, blob, (size_t)len, back), -EPROTO);
	assert_int_equal(recblob_encode(rb, rec, cv, blob, 100), -ENOSPC);
	recblob_destroy(rb);
	recblob_destroy(other);
	recblob_destroy(NULL);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_pcm_counts),
		cmocka_unit_test(test_device_counts),
		cmocka_unit_test(test_floats_kept),
		cmocka_unit_test(test_damage_refused),
	};

	return cmocka_run_group_tests_name("recblob", tests, h_dir_setup, h_dir_teardown);
}
