/*
 * test_level.c - the live level: each bucket is the minimum and maximum of
 * its frames, the ring keeps the last second in order across its wrap, the
 * peak is the largest |x| in it; a reader on another thread always sees
 * whole buckets (also under ThreadSanitizer).
 */
#include "harness.h"

#include "level.h"

#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>

#define RATE 51200.0
#define PER 512				/* frames per bucket at RATE */

/* Frame k of channel c: a ramp of bucket numbers, so each bucket's extremes are known. */
static float value(size_t k, size_t c)
{
	size_t b = k / PER, j = k % PER;

	return (float)((double)b * (c ? -1.0 : 1.0) + (double)j / PER);
}

static void test_buckets_ring_peak(void **s)
{
	static float frames[2 * 3000];
	static struct level_snapshot ls;
	struct level *l;
	size_t k = 0;

	(void)s;
	assert_int_equal(level_create(&l, 0, RATE), -EINVAL);
	assert_int_equal(level_create(&l, 2, 50), -EINVAL);
	assert_int_equal(level_create(&l, 2, RATE), 0);
	level_get(l, &ls);
	assert_int_equal(ls.n, 0);
	/* 130 buckets in pieces of 2999 frames (no piece on a bucket's edge): the last 100 held */
	while (k < 130 * PER) {
		size_t n = 130 * PER - k < 2999 ? 130 * PER - k : 2999;

		for (size_t i = 0; i < n; i++)
			for (size_t c = 0; c < 2; c++)
				frames[i * 2 + c] = value(k + i, c);
		level_push(l, frames, n);
		k += n;
	}
	level_get(l, &ls);
	assert_int_equal(ls.nch, 2);
	assert_int_equal(ls.n, LEVEL_POINTS);
	assert_true(fabs(ls.seconds - 100.0 * PER / RATE) < 1e-12);
	for (size_t b = 0; b < LEVEL_POINTS; b++) {
		size_t bucket = 30 + b;		/* oldest first: buckets 30 .. 129 */

		assert_true(ls.lo[0][b] == value(bucket * PER, 0));
		assert_true(ls.hi[0][b] == value(bucket * PER + PER - 1, 0));
		assert_true(ls.lo[1][b] == value(bucket * PER, 1));
		assert_true(ls.hi[1][b] == value(bucket * PER + PER - 1, 1));
	}
	assert_true(ls.peak[0] == value(130 * PER - 1, 0));	/* 129 + 511/512 */
	assert_true(ls.peak[1] == fabsf(value(129 * PER, 1)));	/* |-129| beats -128.002 */
	level_destroy(l);
	level_destroy(NULL);
}

static struct level *shared;
static atomic_int writing;

static void *writer(void *arg)
{
	static float frames[2 * 4096];

	(void)arg;
	for (int round = 0; round < 200; round++) {
		for (size_t i = 0; i < 4096; i++)	/* every frame of a round: the round's value */
			frames[2 * i] = frames[2 * i + 1] = (float)round;
		level_push(shared, frames, 4096);
	}
	atomic_store(&writing, 0);
	return NULL;
}

/* Read while written: each bucket is some round's, whole (min == max, both channels alike). */
static void test_reader_sees_whole_buckets(void **s)
{
	static struct level_snapshot ls;
	pthread_t t;
	int reads = 0;

	(void)s;
	assert_int_equal(level_create(&shared, 2, RATE), 0);
	atomic_store(&writing, 1);
	assert_int_equal(pthread_create(&t, NULL, writer, NULL), 0);
	while (atomic_load(&writing) || reads == 0) {
		level_get(shared, &ls);
		for (size_t b = 0; b + 1 < ls.n; b++) {
			if (ls.lo[0][b] != ls.hi[0][b] && ls.lo[0][b] + 1 != ls.hi[0][b])
				fail_msg("bucket %zu: %g..%g spans rounds that are not neighbours", b,
					 ls.lo[0][b], ls.hi[0][b]);
			assert_true(ls.lo[1][b] == ls.lo[0][b] && ls.hi[1][b] == ls.hi[0][b]);
			assert_true(ls.lo[0][b + 1] >= ls.lo[0][b]);	/* in time order */
		}
		reads++;
	}
	pthread_join(t, NULL);
	level_get(shared, &ls);
	assert_int_equal(ls.n, LEVEL_POINTS);
	assert_true(ls.peak[0] == 199.0f);
	level_destroy(shared);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_buckets_ring_peak),
		cmocka_unit_test(test_reader_sees_whole_buckets),
	};

	return cmocka_run_group_tests_name("level", tests, NULL, NULL);
}
