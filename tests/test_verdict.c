/*
 * test_verdict.c - verdicts, the hit list and the averages, without threads.
 *
 * Records are synthesised here: a hammer pulse (half-sine) and the decaying
 * modes it excites, with or without a second pulse, clipped or not. The
 * averages verdict keeps are checked, bit for bit, against a second spec
 * fed only the records the verdicts select.
 */
#include "harness.h"

#include "detect.h"
#include "spec.h"
#include "verdict.h"

#include <errno.h>
#include <string.h>

enum { N = 2048, NCH = 2, PRE = 100 };
static const double fs = 25600;

/*
 * A record: channel 0 the force (half-sine of width w at PRE, and a second
 * one of relative size a2 at PRE + gap frames when a2 > 0), channel 1 the
 * response (two decaying modes excited by each pulse); clip: the response
 * is cut at +-clip (0 = none).
 */
static void make_record(float *rec, double a2, size_t gap, double clip)
{
	const double w = 0.0003, f1 = 1800, f2 = 3650, z = 0.004;

	memset(rec, 0, sizeof(float) * NCH * N);
	for (int p = 0; p < (a2 > 0 ? 2 : 1); p++) {
		size_t t0 = PRE + (p ? gap : 0);
		double amp = p ? a2 : 1.0;

		for (size_t k = t0; k < N; k++) {
			double t = (double)(k - t0) / fs;

			if (t < w)
				rec[k] += (float)(amp * 500 * sin(M_PI * t / w));
			rec[N + k] += (float)(amp * (40 * exp(-2 * M_PI * f1 * z * t) * sin(2 * M_PI * f1 * t) +
						    15 * exp(-2 * M_PI * f2 * z * t) * sin(2 * M_PI * f2 * t)));
		}
	}
	if (clip > 0)
		for (size_t k = 0; k < N; k++)
			rec[N + k] = (float)fmax(-clip, fmin(clip, rec[N + k]));
}

static void params(struct verdict_params *p, int target, bool overrides)
{
	memset(p, 0, sizeof(*p));
	p->spec = (struct spec_params){ .nfft = N, .rate = fs, .nch = NCH, .force_ch = 0, .pre = PRE,
					.window = SPEC_WIN_RECT };
	p->trig_ch = 0;
	p->full_scale[0] = 5000;
	p->full_scale[1] = 60;
	p->target = target;
	p->overrides = overrides;
}

static struct detect_hit hit(const float *rec, uint64_t frame, bool truncated)
{
	return (struct detect_hit){ .trigger_frame = frame, .time_s = (double)frame / fs,
				    .start_frame = (int64_t)frame - PRE, .truncated = truncated,
				    .data = truncated ? NULL : rec };
}

/* The averages of v equal those of a fresh spec fed recs[i] for every i with use[i]. */
static void assert_same_averages(const struct verdict *v, float (*recs)[NCH * N], const bool *use,
				 size_t n)
{
	struct verdict_params p;
	struct spec *ref;
	static double a[N / 2 + 1], b[N / 2 + 1];
	static double complex ha[N / 2 + 1], hb[N / 2 + 1];

	params(&p, 0, false);
	assert_int_equal(spec_create(&ref, &p.spec), 0);
	for (size_t i = 0; i < n; i++)
		if (use[i])
			spec_add(ref, recs[i]);
	assert_int_equal(spec_get_count(verdict_get_spec(v)), spec_get_count(ref));
	spec_get_amplitude(verdict_get_spec(v), 1, a);
	spec_get_amplitude(ref, 1, b);
	assert_memory_equal(a, b, sizeof(a));
	spec_get_h1(verdict_get_spec(v), 1, ha);
	spec_get_h1(ref, 1, hb);
	assert_memory_equal(ha, hb, sizeof(ha));
	spec_destroy(ref);
}

static void test_verdict_rejects_bad_params(void **s)
{
	struct verdict *v = NULL;
	struct verdict_params p;

	(void)s;
	params(&p, 0, false);
	p.trig_ch = 2;
	assert_int_equal(verdict_create(&v, &p), -EINVAL);	/* trigger channel out of range */
	params(&p, -1, false);
	assert_int_equal(verdict_create(&v, &p), -EINVAL);	/* negative target */
	params(&p, 0, false);
	p.spec.nfft = 31;
	assert_int_equal(verdict_create(&v, &p), -EINVAL);	/* the spectra refuse it */
	assert_null(v);
	verdict_destroy(NULL);
}

static void test_verdict_names_round_trip(void **s)
{
	(void)s;
	for (int k = 0; k < VERDICT_COUNT; k++)
		assert_int_equal(verdict_parse(verdict_name((enum verdict_kind)k)), k);
	assert_string_equal(verdict_name(VERDICT_DOUBLE_HIT), "double_hit");
	assert_string_equal(verdict_name(VERDICT_DATA_GAP), "data_gap");
	assert_null(verdict_name(VERDICT_NONE));
	assert_int_equal(verdict_parse(NULL), VERDICT_NONE);
	assert_int_equal(verdict_parse("bounced"), VERDICT_NONE);
}

/* Each kind of record gets its verdict; only the clean ones are averaged. */
static void test_verdict_judges_each_record(void **s)
{
	static float recs[6][NCH * N];
	const bool use[6] = { true, false, false, false, false, true };
	struct verdict_params p;
	struct verdict *v;
	struct detect_hit dh;

	(void)s;
	make_record(recs[0], 0, 0, 0);				/* clean */
	make_record(recs[1], 0.5, (size_t)(0.002 * fs), 0);	/* second pulse 2 ms later */
	make_record(recs[2], 0, 0, 30);				/* response clipped flat */
	make_record(recs[3], 0, 0, 0);				/* truncated */
	make_record(recs[4], 0, 0, 0);				/* across a gap */
	make_record(recs[5], 0, 0, 0);				/* clean, accepted without judging */
	params(&p, 0, false);
	assert_int_equal(verdict_create(&v, &p), 0);
	for (int i = 0; i < 6; i++) {
		dh = hit(recs[i], 10000 * (uint64_t)(i + 1), i == 3);
		assert_int_equal(verdict_add(v, &dh, i == 4 ? VERDICT_DATA_GAP : i == 5 ? VERDICT_ACCEPTED
							  : VERDICT_NONE, VERDICT_NONE, 40 + i), i + 1);
	}
	assert_int_equal(verdict_get_hit(v, 0)->kind, VERDICT_ACCEPTED);
	assert_int_equal(verdict_get_hit(v, 1)->kind, VERDICT_DOUBLE_HIT);
	assert_true(verdict_get_hit(v, 1)->ratio > 0.3);	/* the second pulse is half the first */
	assert_true(verdict_get_hit(v, 0)->ratio < 0.1);
	assert_int_equal(verdict_get_hit(v, 2)->kind, VERDICT_OVERLOAD);
	assert_near(verdict_get_hit(v, 2)->peak[1], 30, 0);
	assert_int_equal(verdict_get_hit(v, 3)->kind, VERDICT_TRUNCATED);
	assert_false(verdict_get_hit(v, 3)->has_peak);
	assert_int_equal(verdict_get_hit(v, 4)->kind, VERDICT_DATA_GAP);
	assert_int_equal(verdict_get_hit(v, 5)->kind, VERDICT_ACCEPTED);
	assert_int_equal(verdict_get_hit(v, 4)->record, 44);
	assert_int_equal(verdict_get_hit(v, 2)->frame, 30000);
	assert_int_equal(verdict_get_accepted(v), 2);
	assert_int_equal(verdict_get_rejected(v), 4);
	assert_same_averages(v, recs, use, 6);
	verdict_destroy(v);
}

/* Past the target an acceptable hit is not_used, and never averaged. */
static void test_verdict_target(void **s)
{
	static float recs[4][NCH * N];
	const bool use[4] = { true, false, true, false };
	struct verdict_params p;
	struct verdict *v;

	(void)s;
	for (int i = 0; i < 4; i++)
		make_record(recs[i], i == 1 ? 0.6 : 0, 40, 0);
	params(&p, 2, false);
	assert_int_equal(verdict_create(&v, &p), 0);
	for (int i = 0; i < 4; i++) {
		struct detect_hit dh = hit(recs[i], 5000 * (uint64_t)(i + 1), false);

		verdict_add(v, &dh, VERDICT_NONE, VERDICT_NONE, -1);
		assert_int_equal(verdict_at_target(v), i >= 2);
	}
	assert_int_equal(verdict_get_hit(v, 1)->kind, VERDICT_DOUBLE_HIT);
	assert_int_equal(verdict_get_hit(v, 3)->kind, VERDICT_NOT_USED);
	assert_same_averages(v, recs, use, 4);
	verdict_destroy(v);
}

/*
 * Overrides: reject the last accepted hit, accept a double hit, undo an
 * override; the averages always equal the records the verdicts select.
 */
static void test_verdict_overrides_are_exact(void **s)
{
	static float recs[3][NCH * N];
	struct verdict_params p;
	struct verdict *v;
	struct detect_hit dh;
	char msg[160];

	(void)s;
	make_record(recs[0], 0, 0, 0);
	make_record(recs[1], 0, 0, 0);
	make_record(recs[2], 0.7, (size_t)(0.003 * fs), 0);
	params(&p, 0, true);
	assert_int_equal(verdict_create(&v, &p), 0);
	assert_int_equal(verdict_override(v, true, msg, sizeof(msg)), -ENOENT);
	assert_string_equal(msg, "no hit yet in this session");
	for (int i = 0; i < 2; i++) {
		dh = hit(recs[i], 8000 * (uint64_t)(i + 1), false);
		verdict_add(v, &dh, VERDICT_NONE, VERDICT_NONE, -1);
	}
	assert_int_equal(verdict_override(v, true, msg, sizeof(msg)), -EALREADY);
	assert_string_equal(msg, "hit 2 is already accepted");
	assert_int_equal(verdict_override(v, false, msg, sizeof(msg)), 2);	/* reject hit 2 */
	assert_int_equal(verdict_get_hit(v, 1)->kind, VERDICT_OPERATOR);
	assert_int_equal(verdict_get_hit(v, 1)->overrode, VERDICT_ACCEPTED);
	assert_same_averages(v, recs, (const bool[]){ true, false, false }, 3);
	assert_int_equal(verdict_override(v, true, msg, sizeof(msg)), 2);	/* and back */
	assert_int_equal(verdict_get_hit(v, 1)->kind, VERDICT_ACCEPTED);
	assert_int_equal(verdict_get_hit(v, 1)->overrode, VERDICT_NONE);
	assert_same_averages(v, recs, (const bool[]){ true, true, false }, 3);

	dh = hit(recs[2], 30000, false);
	verdict_add(v, &dh, VERDICT_NONE, VERDICT_NONE, -1);
	assert_int_equal(verdict_get_hit(v, 2)->kind, VERDICT_DOUBLE_HIT);
	assert_int_equal(verdict_override(v, true, msg, sizeof(msg)), 3);	/* accept the double */
	assert_int_equal(verdict_get_hit(v, 2)->overrode, VERDICT_DOUBLE_HIT);
	assert_int_equal(verdict_get_accepted(v), 3);
	assert_int_equal(verdict_get_rejected(v), 0);
	assert_same_averages(v, recs, (const bool[]){ true, true, true }, 3);
	assert_int_equal(verdict_override(v, false, msg, sizeof(msg)), 3);	/* undo: double again */
	assert_int_equal(verdict_get_hit(v, 2)->kind, VERDICT_DOUBLE_HIT);
	assert_int_equal(verdict_get_hit(v, 2)->overrode, VERDICT_NONE);
	assert_same_averages(v, recs, (const bool[]){ true, true, false }, 3);

	dh = hit(NULL, 40000, true);
	verdict_add(v, &dh, VERDICT_NONE, VERDICT_NONE, -1);
	assert_int_equal(verdict_override(v, true, msg, sizeof(msg)), -EINVAL);
	assert_string_equal(msg, "hit 4 is truncated: its record is not one hit's data");
	verdict_destroy(v);
}

/* The records kept for verdict_override_hit: recs[record]. */
static float (*kept)[NCH * N];

static int get_kept(void *arg, long record, float *rec)
{
	(void)arg;
	memcpy(rec, kept[record], sizeof(float) * NCH * N);
	return 0;
}

/*
 * Any hit by its index: rejecting hit 2 of 5 and accepting the double hit
 * 3 give the averages a fresh spectrum of the records then accepted gives,
 * bit for bit, in hit order (hit 1, 3, 4, 5, not the order of the
 * overrides); the last hit is still taken out exactly after; a truncated
 * hit, one past the end and a record not kept are refused with the reason.
 */
static void test_verdict_override_any_hit(void **s)
{
	static float recs[6][NCH * N];
	struct verdict_params p;
	struct verdict *v;
	struct detect_hit dh;
	char msg[160];

	(void)s;
	for (int i = 0; i < 5; i++)
		make_record(recs[i], i == 2 ? 0.6 : 0, (size_t)(0.002 * fs), 0);
	for (int i = 0; i < 5; i++)	/* the hits differ: scaled, so the sums' order shows */
		for (size_t k = 0; k < NCH * N; k++)
			recs[i][k] *= 1.0f - 0.05f * (float)i;
	kept = recs;
	params(&p, 0, true);
	assert_int_equal(verdict_create(&v, &p), 0);
	for (int i = 0; i < 5; i++) {
		dh = hit(recs[i], 8000 * (uint64_t)(i + 1), false);
		verdict_add(v, &dh, VERDICT_NONE, VERDICT_NONE, i);
	}
	assert_int_equal(verdict_get_hit(v, 2)->kind, VERDICT_DOUBLE_HIT);
	assert_int_equal(verdict_get_accepted(v), 4);		/* 1, 2, 4, 5 */
	assert_int_equal(verdict_override_hit(v, 2, false, get_kept, NULL, msg, sizeof(msg)), 2);
	assert_string_equal(msg, "hit 2 rejected");
	assert_same_averages(v, recs, (const bool[]){ true, false, false, true, true }, 5);
	assert_int_equal(verdict_override_hit(v, 3, true, get_kept, NULL, msg, sizeof(msg)), 3);
	assert_int_equal(verdict_get_hit(v, 2)->overrode, VERDICT_DOUBLE_HIT);
	assert_int_equal(verdict_get_accepted(v), 4);
	assert_int_equal(verdict_get_rejected(v), 1);
	assert_same_averages(v, recs, (const bool[]){ true, false, true, true, true }, 5);
	/* the last hit, through either call, still comes out exactly */
	assert_int_equal(verdict_override_hit(v, 5, false, get_kept, NULL, msg, sizeof(msg)), 5);
	assert_same_averages(v, recs, (const bool[]){ true, false, true, true, false }, 5);
	assert_int_equal(verdict_override(v, true, msg, sizeof(msg)), 5);
	assert_same_averages(v, recs, (const bool[]){ true, false, true, true, true }, 5);
	/* and hit 2 back: the operator's reject undone, its automatic verdict again */
	assert_int_equal(verdict_override_hit(v, 2, true, get_kept, NULL, msg, sizeof(msg)), 2);
	assert_int_equal(verdict_get_hit(v, 1)->kind, VERDICT_ACCEPTED);
	assert_int_equal(verdict_get_hit(v, 1)->overrode, VERDICT_NONE);
	assert_same_averages(v, recs, (const bool[]){ true, true, true, true, true }, 5);

	assert_int_equal(verdict_override_hit(v, 9, true, get_kept, NULL, msg, sizeof(msg)), -ENOENT);
	assert_string_equal(msg, "no hit 9 in this session (it has 5)");
	assert_int_equal(verdict_override_hit(v, 4, true, get_kept, NULL, msg, sizeof(msg)), -EALREADY);
	dh = hit(NULL, 60000, true);
	verdict_add(v, &dh, VERDICT_NONE, VERDICT_NONE, -1);
	assert_int_equal(verdict_override_hit(v, 6, true, get_kept, NULL, msg, sizeof(msg)), -EINVAL);
	assert_string_equal(msg, "hit 6 is truncated: its record is not one hit's data");
	dh = hit(recs[1], 70000, false);
	verdict_add(v, &dh, VERDICT_NONE, VERDICT_NONE, -1);	/* hit 7: its record not kept */
	assert_int_equal(verdict_override_hit(v, 1, false, get_kept, NULL, msg, sizeof(msg)), -ENOTSUP);
	assert_string_equal(msg, "hit 7's record is not kept ([store] keep_records = off): "
			    "only the last hit can be overridden");
	assert_int_equal(verdict_get_accepted(v), 6);
	verdict_destroy(v);
}

static void test_verdict_without_overrides_refuses_them(void **s)
{
	static float rec[NCH * N];
	struct verdict_params p;
	struct verdict *v;
	struct detect_hit dh = hit(rec, 1000, false);
	char msg[160];

	(void)s;
	make_record(rec, 0, 0, 0);
	params(&p, 0, false);
	assert_int_equal(verdict_create(&v, &p), 0);
	verdict_add(v, &dh, VERDICT_NONE, VERDICT_NONE, -1);
	assert_int_equal(verdict_override(v, false, msg, sizeof(msg)), -ENOTSUP);
	verdict_destroy(v);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_verdict_rejects_bad_params),
		cmocka_unit_test(test_verdict_names_round_trip),
		cmocka_unit_test(test_verdict_judges_each_record),
		cmocka_unit_test(test_verdict_target),
		cmocka_unit_test(test_verdict_overrides_are_exact),
		cmocka_unit_test(test_verdict_override_any_hit),
		cmocka_unit_test(test_verdict_without_overrides_refuses_them),
	};

	return cmocka_run_group_tests_name("verdict", tests, NULL, NULL);
}
