/*
 * test_runstop.c - the run's session hooks: a per-hit event after each
 * verdict, the stream ended at the hit that reaches the target, and an
 * early finish on request. A run that stops at its target must store
 * exactly what a full replay with the same target stores for those hits:
 * the same verdicts and the same spectra, bit for bit.
 */
#include "harness.h"

#include "cfg.h"
#include "run.h"
#include "store.h"

#include <signal.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

#define TARGET 3

static const char *dir;
static char db[600];
static struct h_fix fix;

struct events {
	int n;
	struct run_hit_event ev[64];
	char reason[64][32];
	int finish_after;		/* set *finish after this many hits (0: never) */
	atomic_int *finish;
};

static void on_hit(void *arg, const struct run_hit_event *ev)
{
	struct events *e = arg;

	assert_true(e->n < 64);
	e->ev[e->n] = *ev;
	snprintf(e->reason[e->n], sizeof(e->reason[0]), "%s", verdict_name(ev->verdict));
	e->n++;
	if (e->finish_after && e->n == e->finish_after)
		*e->finish = 1;
}

/* replay the 2-accelerometer fixture with averages = TARGET; returns the run id */
static int64_t one_run(bool stop_at_target, struct events *e, atomic_int *finish)
{
	static struct cfg c;
	struct run_opts o = { .wheel = "W-S", .stop_at_target = stop_at_target, .on_hit = on_hit,
			      .on_hit_arg = e, .finish = finish };
	struct run_result res;
	struct store *st;
	struct run *r;
	char conf[600];

	snprintf(conf, sizeof(conf), "%s/wheel_2acc_51k2.conf", FIXTURE_DIR);
	assert_int_equal(cfg_load(&c, conf), 0);
	snprintf(c.acq.file, sizeof(c.acq.file), "%s/wheel_2acc_51k2.flac", GEN_DIR);
	c.an.averages = TARGET;
	assert_int_equal(run_create(&r, &c, &o), 0);
	assert_int_equal(run_execute(r), 0);
	assert_int_equal(store_open(&st, db, STORE_RW), 0);
	assert_int_equal(run_store(r, st), 0);
	run_get_result(r, &res);
	store_close(st);
	run_destroy(r);
	assert_int_equal(res.hits, e->n);	/* one event per stored hit */
	return res.run_id;
}

static int setup(void **state)
{
	(void)state;
	dir = h_tmpdir();
	snprintf(db, sizeof(db), "%s/s.db", dir);
	return h_fix_load(&fix, "wheel_2acc_51k2");
}

static int teardown(void **state)
{
	(void)state;
	h_rmdir(dir);
	return 0;
}

static void test_stop_at_target_equals_replay(void **state)
{
	static struct events full, session;
	int expect_hits = 0, accepted = 0;
	int64_t a, b;
	char sql[512];

	(void)state;
	/* the truth: hits in order (those below the trigger level are never seen)
	 * up to and including the TARGET-th accepted one */
	for (int i = 0; i < fix.nh && accepted < TARGET; i++) {
		if (strcmp(fix.h[i].expect, "below") == 0)
			continue;
		expect_hits++;
		accepted += strcmp(fix.h[i].expect, "accepted") == 0;
	}
	assert_int_equal(accepted, TARGET);

	a = one_run(false, &full, NULL);
	b = one_run(true, &session, NULL);
	assert_int_equal(session.n, expect_hits);
	assert_true(full.n > session.n);	/* the replay went on to the end */
	for (int i = 0, k = 0; i < fix.nh && k < session.n; i++) {
		if (strcmp(fix.h[i].expect, "below") == 0)
			continue;
		assert_string_equal(session.reason[k], fix.h[i].expect);
		assert_string_equal(full.reason[k], session.reason[k]);
		assert_near(session.ev[k].time_s, fix.h[i].t, 0.01);
		assert_int_equal(session.ev[k].index, k + 1);
		k++;
	}
	assert_int_equal(session.ev[session.n - 1].accepted, TARGET);
	assert_int_equal(session.ev[session.n - 1].rejected, session.n - TARGET);
	for (int k = session.n; k < full.n; k++)	/* the replay's later hits are not used */
		assert_true(strcmp(full.reason[k], "accepted") != 0);

	/* the stored runs: the same first hits, the same spectra and peaks, bit for bit */
	snprintf(sql, sizeof(sql), "SELECT idx, sample_index, time_s, status, reason, double_hit_ratio"
		 " FROM hits WHERE run_id = ? ORDER BY idx LIMIT %d", session.n);
	assert_int_equal(h_same_rows(db, sql, a, b), session.n);
	assert_true(h_same_rows(db, "SELECT channel, quantity, frequency_hz, magnitude, phase_deg,"
				" coherence FROM spectrum_lines WHERE run_id = ?"
				" ORDER BY channel, quantity, frequency_hz", a, b) > 30000);
	assert_true(h_same_rows(db, "SELECT channel, kind, frequency_hz, level_db, damping_ratio"
				" FROM peaks WHERE run_id = ? ORDER BY channel, frequency_hz", a, b) > 10);
	assert_int_equal(h_same_rows(db, "SELECT accepted FROM runs WHERE id = ?", a, b), 1);
}

static void test_finish_keeps_what_it_has(void **state)
{
	static struct events e;
	atomic_int finish = 0;

	(void)state;
	e.finish_after = 2;
	e.finish = &finish;
	one_run(false, &e, &finish);
	assert_int_equal(e.n, 2);	/* nothing judged after the request */
	assert_string_equal(e.reason[0], "accepted");
	assert_string_equal(e.reason[1], "accepted");
}

static void slow_first_hit(void *arg, const struct run_hit_event *ev)
{
	(void)arg;
	if (ev->index == 1)
		usleep(1000000);	/* the processing thread stalls for a second */
}

/*
 * A live source (replay paced in real time) into a ring of 0.16 s while the
 * processing thread stalls for a second: the frames that do not fit are
 * dropped and counted, never hidden. Every frame of the file is either
 * processed or counted as dropped; the overrun is a stored gap; no accepted
 * hit spans it.
 */
static void test_overrun_is_counted(void **state)
{
	static struct cfg c;
	struct run_opts o = { .wheel = "W-OVR", .realtime = true, .on_hit = slow_first_hit,
			      .ring_frames = 8192 };
	struct run_result res;
	struct run_acq_live live;
	struct store *st;
	struct run *r;
	char conf[600], sql[1024];

	(void)state;
	snprintf(conf, sizeof(conf), "%s/wheel_2acc_51k2.conf", FIXTURE_DIR);
	assert_int_equal(cfg_load(&c, conf), 0);
	snprintf(c.acq.file, sizeof(c.acq.file), "%s/wheel_2acc_51k2.flac", GEN_DIR);
	assert_int_equal(run_create(&r, &c, &o), 0);
	h_stderr_begin();
	assert_int_equal(run_execute(r), 0);
	assert_non_null(strstr(h_stderr_end(), "(overrun)"));
	run_get_live(r, &live);
	assert_int_equal(store_open(&st, db, STORE_RW), 0);
	assert_int_equal(run_store(r, st), 0);
	store_close(st);
	run_get_result(r, &res);
	run_destroy(r);
	assert_true(live.overruns >= 1);
	assert_true(live.gaps >= 1 && !live.device_lost);
	assert_true(live.overrun_frames > 40000);	/* most of a second at 51.2 kHz */
	{	/* the file's length, from libsndfile */
		SF_INFO info = { 0 };
		SNDFILE *sf = sf_open(c.acq.file, SFM_READ, &info);

		assert_non_null(sf);
		sf_close(sf);
		assert_int_equal(res.frames + live.overrun_frames, (uint64_t)info.frames);
	}
	snprintf(sql, sizeof(sql), "SELECT count(*) FROM gaps WHERE run_id = %lld AND kind = 'overrun'",
		 (long long)res.run_id);
	assert_int_equal(h_sql_int(db, sql), live.gaps);
	snprintf(sql, sizeof(sql), "SELECT count(*) FROM hits h JOIN hit_records k"
		 " ON k.run_id = h.run_id AND k.hit_idx = h.idx"
		 " JOIN gaps g ON g.run_id = h.run_id WHERE h.run_id = %lld AND h.status = 'accepted'"
		 " AND g.sample_index > k.start_frame AND g.sample_index < k.start_frame + 32768",
		 (long long)res.run_id);
	assert_int_equal(h_sql_int(db, sql), 0);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_stop_at_target_equals_replay),
		cmocka_unit_test(test_finish_keeps_what_it_has),
		cmocka_unit_test(test_overrun_is_counted),
	};

	return cmocka_run_group_tests(tests, setup, teardown);
}
