/*
 * test_rec.c - session recordings: counts written through rec come back
 * bit-exact from the FLAC (the 24-bit extremes among them, a count too
 * large clipped and said so), the metadata parses back to the conversion
 * that was written, an unfinished or discarded recording leaves no file,
 * and a damaged header is an error naming the file and the line.
 */
#include "harness.h"

#include "cfg.h"
#include "drv.h"
#include "rec.h"

#include <errno.h>
#include <sndfile.h>
#include <stdio.h>
#include <string.h>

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

/* A configuration of two channels and a driver that has counts, as the iio driver fills it. */
static void make(struct cfg *c, struct drv *d)
{
	cfg_defaults(c);
	c->ch[1].kind = CFG_CHAN_FORCE;
	snprintf(c->ch[1].name, sizeof(c->ch[1].name), "force");
	c->ch[1].sensitivity = 2.25;
	c->ch[1].index = 5;
	memset(d, 0, sizeof(*d));
	d->nch = 2;
	d->rate = 51200;
	d->has_raw = true;
	d->vpc[0] = 5.0 / 8388608.0;
	d->vpc[1] = 0.1 / 3.0;		/* not a short decimal: must round-trip */
	d->offset[0] = 0;
	d->offset[1] = -12.5;
}

static void test_round_trip(void **s)
{
	static struct cfg c;
	struct drv d;
	struct rec *w;
	struct rec_info ri;
	char path[600], part[620];
	static int32_t counts[2 * 1000], back[2 * 1000];
	SF_INFO info = { 0 };
	SNDFILE *sf;
	const char *err;

	(void)s;
	make(&c, &d);
	for (int k = 0; k < 2000; k++)
		counts[k] = (int32_t)((k * 7919) % 16777216) - 8388608;
	counts[0] = 8388607;
	counts[1] = -8388608;
	snprintf(path, sizeof(path), "%s/s.flac", dir);
	snprintf(part, sizeof(part), "%s.part", path);
	assert_int_equal(rec_open(&w, path, &c, &d, "W-9"), 0);
	assert_true(h_exists(part));
	assert_false(h_exists(path));		/* not under its name until finished */
	assert_int_equal(rec_write(w, counts, 600), 0);
	assert_int_equal(rec_write(w, counts + 1200, 400), 0);
	assert_int_equal(rec_get_frames(w), 1000);
	assert_int_equal(rec_close(w, true), 0);
	assert_false(h_exists(part));
	sf = sf_open(path, SFM_READ, &info);
	assert_non_null(sf);
	assert_int_equal(info.format, SF_FORMAT_FLAC | SF_FORMAT_PCM_24);
	assert_int_equal(info.frames, 1000);
	assert_int_equal(sf_readf_int(sf, back, 1000), 1000);
	for (int k = 0; k < 2000; k++)
		if (back[k] >> 8 != counts[k])
			fail_msg("count %d: %d, written %d", k, back[k] >> 8, counts[k]);
	assert_string_equal(sf_get_string(sf, SF_STR_TITLE), "W-9");
	assert_int_equal(rec_parse(sf_get_string(sf, SF_STR_COMMENT), path, &ri), 1);
	sf_close(sf);
	assert_int_equal(ri.nch, 2);
	assert_string_equal(ri.ch[0].name, "radial");
	assert_string_equal(ri.ch[1].name, "force");
	assert_int_equal(ri.ch[1].index, 5);
	assert_true(ri.ch[1].force && !ri.ch[0].force);
	assert_true(ri.ch[0].vpc == d.vpc[0] && ri.ch[1].vpc == d.vpc[1]);	/* exactly */
	assert_true(ri.ch[1].offset == -12.5 && ri.ch[1].sensitivity == 2.25);

	/* a count beyond 24 bits is clipped, and said once */
	counts[0] = 9000000;
	counts[2] = -9000000;
	assert_int_equal(rec_open(&w, path, &c, &d, NULL), 0);
	h_stderr_begin();
	assert_int_equal(rec_write(w, counts, 2), 0);
	err = h_stderr_end();
	assert_non_null(strstr(err, "does not fit 24 bits"));
	assert_int_equal(rec_close(w, true), 0);
	sf = sf_open(path, SFM_READ, &info);
	assert_int_equal(sf_readf_int(sf, back, 2), 2);
	sf_close(sf);
	assert_int_equal(back[0] >> 8, 8388607);
	assert_int_equal(back[2] >> 8, -8388608);
}

static void test_discarded_and_no_counts(void **s)
{
	static struct cfg c;
	struct drv d;
	struct rec *w = NULL;
	char path[600], part[620];
	int32_t counts[4] = { 1, 2, 3, 4 };
	const char *err;

	(void)s;
	make(&c, &d);
	snprintf(path, sizeof(path), "%s/gone.flac", dir);
	snprintf(part, sizeof(part), "%s.part", path);
	assert_int_equal(rec_open(&w, path, &c, &d, "W"), 0);
	assert_int_equal(rec_write(w, counts, 2), 0);
	assert_int_equal(rec_close(w, false), 0);
	assert_false(h_exists(path));
	assert_false(h_exists(part));
	assert_int_equal(rec_close(NULL, true), 0);
	/* a driver without counts (replay) has nothing to record */
	d.has_raw = false;
	h_stderr_begin();
	assert_int_equal(rec_open(&w, path, &c, &d, "W"), -ENOTSUP);
	err = h_stderr_end();
	assert_non_null(strstr(err, "delivers no raw counts"));
	/* a directory that is not there */
	d.has_raw = true;
	snprintf(path, sizeof(path), "%s/no/such/dir.flac", dir);
	h_stderr_begin();
	assert_true(rec_open(&w, path, &c, &d, "W") < 0);
	err = h_stderr_end();
	assert_non_null(strstr(err, "no/such/dir.flac.part"));
}

static void test_parse(void **s)
{
	struct rec_info ri;
	const char *err;

	(void)s;
	assert_int_equal(rec_parse(NULL, "x.flac", &ri), 0);
	assert_int_equal(rec_parse("recorded at the lab", "x.flac", &ri), 0);
	assert_int_equal(rec_parse("impactd-recording 1\n"
				   "channel a index=0 kind=acceleration sensitivity=10 vpc=1e-6 offset=0\n"
				   "channel b index=3 kind=force sensitivity=2.25 vpc=2e-6 offset=1\n",
				   "x.flac", &ri), 1);
	assert_int_equal(ri.nch, 2);
	assert_true(ri.ch[1].force && ri.ch[1].index == 3 && ri.ch[1].offset == 1);
	h_stderr_begin();
	assert_int_equal(rec_parse("impactd-recording 1\n"
				   "channel a index=0 kind=acceleration sensitivity=10 vpc=1e-6 offset=0\n"
				   "channel b index=3 kind=force sensitivity=2.25 vpc=-2e-6 offset=1\n",
				   "bad.flac", &ri), -EINVAL);
	err = h_stderr_end();
	if (strstr(err, "bad.flac: recording metadata, line 3") == NULL)
		fail_msg("message: %s", err);
	h_stderr_begin();
	assert_int_equal(rec_parse("impactd-recording 1\nchannel a index=1.5 kind=force "
				   "sensitivity=1 vpc=1 offset=0\n", "bad.flac", &ri), -EINVAL);
	assert_int_equal(rec_parse("impactd-recording 1\nchannel a index=1 kind=volts "
				   "sensitivity=1 vpc=1 offset=0\n", "bad.flac", &ri), -EINVAL);
	assert_int_equal(rec_parse("impactd-recording 1\n", "bad.flac", &ri), -EINVAL);
	err = h_stderr_end();
	assert_non_null(strstr(err, "names no channel"));
}

/*
 * Replayed, a recording gives the frames the device gave: each count
 * converted with the recorded conversion, as a fraction of range_v in
 * float, times range_v * units per volt in float; its
 * channels are found by name, in any configured order, and a configured
 * channel it does not hold is an error naming it.
 */
static void test_replay_of_a_recording(void **s)
{
	static struct cfg c, rc;
	struct drv d, *r;
	struct rec *w;
	char path[600];
	static int32_t counts[2 * 500];
	static float frames[2 * 4096];
	ssize_t n;
	const char *err;

	(void)s;
	make(&c, &d);
	for (int k = 0; k < 1000; k++)
		counts[k] = (k % 2 ? 1 : -1) * (int32_t)(k * 8101 % 8388607);
	snprintf(path, sizeof(path), "%s/r.flac", dir);
	assert_int_equal(rec_open(&w, path, &c, &d, "W"), 0);
	assert_int_equal(rec_write(w, counts, 500), 0);
	assert_int_equal(rec_close(w, true), 0);

	rc = c;				/* the same channels, the other way round */
	rc.ch[0] = c.ch[1];
	rc.ch[1] = c.ch[0];
	snprintf(rc.acq.driver, sizeof(rc.acq.driver), "replay");
	snprintf(rc.acq.file, sizeof(rc.acq.file), "%s", path);
	assert_int_equal(drv_open(&r, &rc, false), 0);
	assert_int_equal(drv_start(r), 0);
	n = drv_read(r, frames, 4096);
	assert_int_equal(n, 500);
	for (int k = 0; k < 500; k++)
		for (int ch = 0; ch < 2; ch++) {
			int src = 1 - ch;	/* recorded column */
			float want = (float)(((double)counts[2 * k + src] + d.offset[src]) * d.vpc[src] /
					     rc.acq.range_v) *
				     (float)(rc.acq.range_v * cfg_channel_units_per_volt(&rc.ch[ch]));

			if (memcmp(&frames[2 * k + ch], &want, sizeof(float)) != 0)
				fail_msg("frame %d channel %d: %.9g, expected %.9g", k, ch,
					 frames[2 * k + ch], want);
		}
	assert_int_equal(drv_read(r, frames, 4096), -ENODATA);
	drv_close(r);

	snprintf(rc.ch[0].name, sizeof(rc.ch[0].name), "lateral");
	h_stderr_begin();
	assert_int_equal(drv_open(&r, &rc, false), -EINVAL);
	err = h_stderr_end();
	assert_non_null(strstr(err, "[channel lateral] is not in this recording"));
	assert_non_null(strstr(err, path));
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_round_trip),
		cmocka_unit_test(test_discarded_and_no_counts),
		cmocka_unit_test(test_parse),
		cmocka_unit_test(test_replay_of_a_recording),
	};

	return cmocka_run_group_tests_name("rec", tests, setup, teardown);
}
