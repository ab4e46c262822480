/*
 * test_keep.c - records kept on the keeper thread: in the order kept, each
 * the blob an encoder of its own makes of it, decoded bit for bit, with
 * encoded blobs passed through untouched; also under ThreadSanitizer.
 */
#include "harness.h"

#include "keep.h"
#include "recblob.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define NCH 2
#define N 4096
#define RECORDS 40			/* ten times the slots: keep_put waits for the keeper */

static float rec[RECORDS][NCH * N];

/* Record r: a decay on channel 0, a different one on channel 1, as 24-bit counts' values. */
static void make(int r, const struct recblob_conv *cv)
{
	for (int ch = 0; ch < NCH; ch++)
		for (int i = 0; i < N; i++) {
			double x = 1e5 * (r + 1) * exp(-i / 900.0) * sin(0.05 * (ch + 1) * i + r) +
				   (double)((i * 7919 + r * 104729 + ch) % 13) - 6;
			int32_t c = (int32_t)lround(x);

			rec[r][ch * N + i] = (float)(((double)c + cv[ch].offset) * cv[ch].vpc /
						     cv[ch].range) * cv[ch].gain;
		}
}

static void test_in_order_bit_for_bit(void **s)
{
	struct recblob_conv cv[NCH];
	struct recblob *rb;
	struct keep *k;
	static float back[NCH * N];
	static uint8_t ref[RECBLOB_HEADER + NCH * (RECBLOB_ENTRY + 4 * N)];
	uint64_t bytes = 0;

	(void)s;
	for (int ch = 0; ch < NCH; ch++)
		cv[ch] = (struct recblob_conv){ .valid = true, .offset = ch, .vpc = ldexp(1, -23),
						.range = 1, .gain = 490.3325f };
	for (int r = 0; r < RECORDS; r++)
		make(r, cv);
	assert_int_equal(keep_create(&k, NCH, N, 51200, cv), 0);
	assert_int_equal(recblob_create(&rb, NCH, N, 51200), 0);
	for (int r = 0; r < RECORDS; r++)
		assert_int_equal(keep_put(k, rec[r]), r);
	assert_int_equal(keep_flush(k), 0);
	assert_int_equal(keep_get_count(k), RECORDS);
	for (int r = 0; r < RECORDS; r++) {
		const void *blob;
		size_t len;
		long want = recblob_encode(rb, rec[r], cv, ref, sizeof(ref));
		struct recblob_info info;

		assert_int_equal(keep_get(k, r, &blob, &len), 0);
		assert_int_equal(len, want);
		assert_memory_equal(blob, ref, len);
		assert_int_equal(recblob_info(blob, len, &info), 0);
		assert_int_equal(info.counts, NCH);
		bytes += len;
		assert_int_equal(keep_decode(k, r, back), 0);
		assert_memory_equal(back, rec[r], sizeof(back));
	}
	assert_int_equal(keep_get_bytes(k), bytes);
	assert_int_equal(keep_get(k, RECORDS, &(const void *){ NULL }, &(size_t){ 0 }), -ENOENT);
	recblob_destroy(rb);
	keep_destroy(k);
}

/* A stored run's blobs, kept again: the same bytes, between records encoded here. */
static void test_blobs_pass_through(void **s)
{
	struct recblob_conv cv[NCH];
	struct recblob *rb;
	struct keep *k;
	static uint8_t blob[RECBLOB_HEADER + NCH * (RECBLOB_ENTRY + 4 * N)];
	const void *got;
	size_t len;
	long n;

	(void)s;
	for (int ch = 0; ch < NCH; ch++)
		cv[ch] = (struct recblob_conv){ .valid = true, .vpc = ldexp(1, -15), .range = 1, .gain = 2.0f };
	make(3, cv);
	assert_int_equal(recblob_create(&rb, NCH, N, 51200), 0);
	n = recblob_encode(rb, rec[3], cv, blob, sizeof(blob));
	assert_true(n > 0);
	assert_int_equal(keep_create(&k, NCH, N, 51200, NULL), 0);	/* a source without counts */
	assert_int_equal(keep_put(k, rec[3]), 0);
	assert_int_equal(keep_put_blob(k, blob, (size_t)n), 1);
	assert_int_equal(keep_put_blob(k, blob, 0), -EPROTO);
	assert_int_equal(keep_flush(k), 0);
	assert_int_equal(keep_get(k, 0, &got, &len), 0);
	assert_int_equal(len, RECBLOB_HEADER + NCH * (RECBLOB_ENTRY + 4 * N));	/* float32 */
	assert_int_equal(keep_get(k, 1, &got, &len), 0);
	assert_int_equal(len, n);
	assert_memory_equal(got, blob, len);
	recblob_destroy(rb);
	keep_destroy(k);
	keep_destroy(NULL);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_in_order_bit_for_bit),
		cmocka_unit_test(test_blobs_pass_through),
	};

	return cmocka_run_group_tests_name("keep", tests, NULL, NULL);
}
