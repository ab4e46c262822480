/*
 * test_detect.c - impact detector: exact pretrigger alignment, independence
 * from how the stream is chunked, hold-off against ringing, truncation at
 * both ends of the stream.
 */
#include "harness.h"

#include "detect.h"
#include "win.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

#define NF 200000
#define RATE 10000.0

/* channel 0: hits (decaying ringing); channel 1: the frame number */
static float stream[2 * NF];

static void make_stream(const int *at, int nat, double tau_s)
{
	memset(stream, 0, sizeof(stream));
	for (int k = 0; k < NF; k++)
		stream[2 * k + 1] = (float)k;
	for (int h = 0; h < nat; h++)
		for (int k = at[h]; k < NF; k++) {
			double t = (k - at[h]) / RATE;

			if (t > 12 * tau_s)
				break;
			stream[2 * k] += (float)(100 * exp(-t / tau_s) * cos(2 * M_PI * 700 * t));
		}
}

struct got {
	int n;
	struct detect_hit h[64];
	float first[64];	/* channel 1 at record start: the frame number */
	float trig_val[64];
};

static void run(struct detect_params *p, size_t chunk, struct got *g)
{
	struct detect *d;
	size_t off = 0, used;

	memset(g, 0, sizeof(*g));
	assert_int_equal(detect_create(&d, p), 0);
	while (off < NF) {
		size_t n = NF - off < chunk ? NF - off : chunk;

		while (n > 0) {
			if (detect_push(d, stream + 2 * off, n, &used) == 1) {
				detect_get_hit(d, &g->h[g->n]);
				if (!g->h[g->n].truncated) {
					g->first[g->n] = g->h[g->n].data[p->block];	/* channel 1, k = 0 */
					g->trig_val[g->n] = g->h[g->n].data[p->pre];	/* channel 0 at the crossing */
				}
				g->n++;
			}
			off += used;
			n -= used;
		}
	}
	if (detect_finish(d) == 1)
		detect_get_hit(d, &g->h[g->n++]);
	assert_int_equal(detect_get_position(d), NF);
	detect_destroy(d);
}

static void test_detect_rejects_bad_params(void **s)
{
	struct detect *d = NULL;
	struct detect_params p = { .nch = 2, .trig_ch = 0, .level = 1, .block = 100, .pre = 10,
				   .rate = RATE };

	(void)s;
	p.trig_ch = 2;
	assert_int_equal(detect_create(&d, &p), -EINVAL);	/* trigger channel out of range */
	p.trig_ch = 0;
	p.level = 0;
	assert_int_equal(detect_create(&d, &p), -EINVAL);	/* no level */
	p.level = 1;
	p.pre = 100;
	assert_int_equal(detect_create(&d, &p), -EINVAL);	/* pretrigger >= block */
	assert_null(d);
	detect_destroy(NULL);
}

static void test_detect_alignment_and_chunking(void **s)
{
	static const int at[] = { 5000, 40000, 41000, 90000, 150007 };
	struct detect_params p = { .nch = 2, .trig_ch = 0, .level = 50, .block = 4096, .pre = 64,
				   .holdoff = 500, .rate = RATE };
	static struct got a, b, c;

	(void)s;
	make_stream(at, 5, 0.01);
	run(&p, 1, &a);
	run(&p, 7, &b);
	run(&p, 65536, &c);
	/* 41000 lies inside the record of 40000: one hit, not two */
	assert_int_equal(a.n, 4);
	assert_int_equal(b.n, a.n);
	assert_int_equal(c.n, a.n);
	for (int i = 0; i < a.n; i++) {
		const int expect[] = { 5000, 40000, 90000, 150007 };

		assert_int_equal(a.h[i].trigger_frame, expect[i]);
		assert_near(a.h[i].time_s, expect[i] / RATE, 1e-12);
		assert_false(a.h[i].truncated);
		/* the record starts exactly pre frames before the crossing */
		assert_near(a.first[i], expect[i] - 64, 0);
		assert_true(fabsf(a.trig_val[i]) >= 50);
		assert_int_equal(b.h[i].trigger_frame, a.h[i].trigger_frame);
		assert_int_equal(c.h[i].trigger_frame, a.h[i].trigger_frame);
		assert_near(b.first[i], a.first[i], 0);
	}
}

/* Ringing longer than the record and the hold-off never triggers again. */
static void test_detect_ringing_does_not_retrigger(void **s)
{
	static const int at[] = { 10000, 120000 };
	struct detect_params p = { .nch = 2, .trig_ch = 0, .level = 20, .block = 1024, .pre = 32,
				   .holdoff = 100, .rate = RATE };
	static struct got g;

	(void)s;
	make_stream(at, 2, 0.2);	/* |x| > 20 for about 0.3 s = 3000 frames */
	run(&p, 4096, &g);
	assert_int_equal(g.n, 2);
	assert_int_equal(g.h[0].trigger_frame, 10000);
	assert_int_equal(g.h[1].trigger_frame, 120000);
}

static void test_detect_truncated_ends(void **s)
{
	static const int at[] = { 20, 100000, NF - 1000 };
	struct detect_params p = { .nch = 2, .trig_ch = 0, .level = 50, .block = 4096, .pre = 64,
				   .holdoff = 500, .rate = RATE };
	static struct got g;

	(void)s;
	make_stream(at, 3, 0.01);
	run(&p, 999, &g);
	assert_int_equal(g.n, 3);
	assert_true(g.h[0].truncated);		/* pretrigger before the first frame */
	assert_int_equal(g.h[0].trigger_frame, 20);
	assert_null(g.h[0].data);
	assert_false(g.h[1].truncated);
	assert_true(g.h[2].truncated);		/* the stream ends inside the record */
	assert_int_equal(g.h[2].trigger_frame, NF - 1000);
}

/* Windows: the closed forms of win.h. */
static void test_windows(void **s)
{
	double w[1000], a;

	(void)s;
	a = win_exp_rate(1000, 100, 0.01, 5000);
	assert_near(a, -log(0.01) * 5000 / 899, 1e-9);
	win_exp(w, 1000, 100, a, 5000);
	assert_near(w[0], 1, 0);
	assert_near(w[100], 1, 0);
	assert_near(w[999], 0.01, 1e-12);
	assert_near(w[550], exp(-a * 450 / 5000.0), 1e-15);
	assert_near(win_exp_rate(1000, 100, 1.0, 5000), 0, 0);
	win_force(w, 1000, 200, 19);
	assert_near(w[199], 1, 0);
	assert_near(w[209], 0.5, 1e-12);	/* the middle of the taper */
	assert_near(w[219], 0, 0);
	for (int k = 200; k < 219; k++)
		assert_true(w[k] < w[k - 1] || k == 200);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_detect_rejects_bad_params),
		cmocka_unit_test(test_detect_alignment_and_chunking),
		cmocka_unit_test(test_detect_ringing_does_not_retrigger),
		cmocka_unit_test(test_detect_truncated_ends),
		cmocka_unit_test(test_windows),
	};

	return cmocka_run_group_tests_name("detect", tests, NULL, NULL);
}
