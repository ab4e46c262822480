/*
 * test_ring.c - SPSC ring: order, wrap-around, full/empty, and a two-thread
 * stream whose every frame is checked against its sequence number.
 */
#include "harness.h"

#include "ring.h"

#include <errno.h>
#include <pthread.h>
#include <stdlib.h>
#include <time.h>

static void test_ring_rejects_bad_params(void **s)
{
	struct ring *r = NULL;

	(void)s;
	assert_int_equal(ring_create(&r, 0, 16), -EINVAL);	/* no channels */
	assert_int_equal(ring_create(&r, 2, 0), -EINVAL);	/* no capacity */
	assert_null(r);						/* untouched on error */
	ring_destroy(NULL);					/* NULL is a no-op */
}

static void test_ring_wrap(void **s)
{
	struct ring *r;
	float in[2 * 10], out[2 * 10];
	float next = 0, expect = 0;

	(void)s;
	assert_int_equal(ring_create(&r, 2, 5), 0);
	assert_int_equal(ring_get_capacity(r), 8);		/* rounded to a power of two */
	for (int round = 0; round < 50; round++) {
		size_t w = (size_t)(round % 7) + 1, n, got;

		for (size_t i = 0; i < 2 * w; i++)
			in[i] = next + (float)i;
		n = ring_write(r, in, w);
		next += (float)(2 * n);
		assert_true(ring_get_fill(r) <= 8);
		got = ring_read(r, out, (size_t)(round % 5) + 1);
		for (size_t i = 0; i < 2 * got; i++)
			assert_near(out[i], expect + (float)i, 0);
		expect += (float)(2 * got);
	}
	/* full: a write copies nothing */
	while (ring_write(r, in, 1) == 1)
		;
	assert_int_equal(ring_get_fill(r), 8);
	assert_int_equal(ring_write(r, in, 3), 0);
	ring_destroy(r);
}

#define STREAM_FRAMES 2000000

static void *producer(void *arg)
{
	struct ring *r = arg;
	float buf[3 * 100];
	size_t sent = 0;

	while (sent < STREAM_FRAMES) {
		size_t n = 1 + sent % 97, off = 0;

		if (n > STREAM_FRAMES - sent)
			n = STREAM_FRAMES - sent;
		for (size_t i = 0; i < n; i++)
			for (size_t c = 0; c < 3; c++)
				buf[3 * i + c] = (float)((sent + i) % 1000003) + (float)c * 0.25f;
		while (off < n)
			off += ring_write(r, buf + 3 * off, n - off);
		sent += n;
	}
	return NULL;
}

static void test_ring_threads(void **s)
{
	struct ring *r;
	pthread_t t;
	float buf[3 * 64];
	size_t got = 0;

	(void)s;
	assert_int_equal(ring_create(&r, 3, 256), 0);
	pthread_create(&t, NULL, producer, r);
	while (got < STREAM_FRAMES) {
		size_t n = ring_read(r, buf, 1 + got % 61);

		for (size_t i = 0; i < n; i++)
			for (size_t c = 0; c < 3; c++)
				if (buf[3 * i + c] != (float)((got + i) % 1000003) + (float)c * 0.25f)
					fail_msg("frame %zu channel %zu out of order", got + i, c);
		got += n;
	}
	pthread_join(t, NULL);
	assert_int_equal(ring_get_fill(r), 0);
	ring_destroy(r);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_ring_rejects_bad_params),
		cmocka_unit_test(test_ring_wrap),
		cmocka_unit_test(test_ring_threads),
	};

	return cmocka_run_group_tests_name("ring", tests, NULL, NULL);
}
