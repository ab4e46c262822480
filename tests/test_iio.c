/*
 * test_iio.c - the libiio driver against a loopback device simulator
 * (tests/fake_iiod.py, which speaks libiio 0.24's iiod protocol on
 * 127.0.0.1): the real libiio client streams known 24-bit samples, which
 * must come out bit-exact in physical units, for 2 and 4 channels, in the
 * little- and big-endian scan formats; the sample rate is read back, and a
 * rate the device cannot do is an error listing the rates it can. And
 * impactd without its live driver (the part iio.so, mod.h) says so.
 */
#include "harness.h"

#include "cfg.h"
#include "drv.h"
#include "log.h"

#include <errno.h>
#include <signal.h>
#include <sndfile.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#define FRAMES 20000

static const char *dir;
static int32_t raw[FRAMES * 4];

struct sim {
	int pid;
	int port;
};

/* Synthetic 24-bit samples, the extremes among them. */
static void make_synthetic(void)
{
	uint32_t x = 0x1234567u;

	for (int i = 0; i < FRAMES * 4; i++) {
		x ^= x << 13;
		x ^= x >> 17;
		x ^= x << 5;
		raw[i] = (int32_t)(x % 16777216u) - 8388608;
	}
	raw[0] = 8388607;
	raw[1] = -8388608;
	raw[2] = 0;
	raw[3] = -1;
}

static int setup(void **state)
{
	(void)state;
	signal(SIGPIPE, SIG_IGN);	/* libiio 0.24's network backend */
	dir = h_tmpdir();
	make_synthetic();
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	h_rmdir(dir);
	return 0;
}

/* extra: more options for the simulator (faults), NULL-terminated; may be NULL */
static struct sim start_sim_with(int nch, const char *fmt, int frames, char *const *extra)
{
	char data[600], *argv[24] = { "--format", (char *)fmt };
	struct sim s = { 0, 0 };
	FILE *f;
	int n = 2;

	for (int i = 0; extra && extra[i] && n < 23; i++)
		argv[n++] = extra[i];
	argv[n] = NULL;
	snprintf(data, sizeof(data), "%s/raw%d.bin", dir, nch);
	f = fopen(data, "wb");
	assert_non_null(f);
	assert_int_equal(fwrite(raw, sizeof(int32_t), (size_t)(frames * nch), f), (size_t)(frames * nch));
	fclose(f);
	s.pid = h_sim_start(data, nch, argv, &s.port);
	return s;
}

static struct sim start_sim(int nch, const char *fmt, int frames)
{
	return start_sim_with(nch, fmt, frames, NULL);
}

static void stop_sim(struct sim s)
{
	h_sim_stop(s.pid);
}

static void make_cfg(struct cfg *c, int port, int nch, double rate)
{
	static const int order[4] = { 1, 0, 3, 2 };	/* not the device's order */

	cfg_defaults(c);
	snprintf(c->acq.driver, sizeof(c->acq.driver), "iio");
	snprintf(c->acq.uri, sizeof(c->acq.uri), "ip:127.0.0.1:%d", port);
	snprintf(c->acq.device, sizeof(c->acq.device), "cf_axi_adc");
	c->acq.sample_rate = rate;
	c->nch = (size_t)nch;
	for (int i = 0; i < nch; i++) {
		snprintf(c->ch[i].name, sizeof(c->ch[i].name), "ch%d", i);
		c->ch[i].index = order[i];
		c->ch[i].kind = i == nch - 1 && nch == 4 ? CFG_CHAN_FORCE : CFG_CHAN_ACCEL;
		c->ch[i].sensitivity = c->ch[i].kind == CFG_CHAN_FORCE ? 2.25 : 10.0 + i;
	}
	c->trig.channel[0] = '\0';
	assert_int_equal(cfg_finish(c), 0);
}

/* The first of n frames that differs from the counts from frame `first` on, or -1. */
static int first_wrong(const struct cfg *c, const float *frames, ssize_t n, int first)
{
	for (ssize_t k = 0; k < n; k++)
		for (size_t ch = 0; ch < c->nch; ch++) {
			int32_t r = raw[(size_t)(first + k) * c->nch + (size_t)c->ch[ch].index];
			/* volts = count * scale [mV] / 1000; over range_v, as float,
			 * times range_v * units per volt */
			float want = (float)((double)r * (0.00059604644775390625 / 1000.0) /
					     c->acq.range_v) *
				     (float)(c->acq.range_v * cfg_channel_units_per_volt(&c->ch[ch]));

			if (memcmp(&frames[(size_t)k * c->nch + ch], &want, sizeof(float)) != 0)
				return first + (int)k;
		}
	return -1;
}

static void stream_and_check(int nch, const char *fmt)
{
	static struct cfg c;
	static float frames[4096 * 4];
	struct sim s = start_sim(nch, fmt, FRAMES);
	struct drv *d;
	int got = 0, wrong;

	make_cfg(&c, s.port, nch, 51200);
	assert_int_equal(drv_open(&d, &c, false), 0);
	assert_near(drv_get_rate(d), 51200, 0);		/* read back from the device */
	assert_int_equal(drv_start(d), 0);
	while (got < FRAMES - 4096) {			/* the device stalls after its data */
		ssize_t n = drv_read(d, frames, 4096);

		assert_true(n > 0);
		if ((wrong = first_wrong(&c, frames, n, got)) >= 0)
			fail_msg("%s, %d channels: frame %d differs from its counts", fmt, nch, wrong);
		got += (int)n;
	}
	drv_stop(d);
	drv_close(d);
	stop_sim(s);
}

/* The samples of a recorded fixture (24-bit WAV: force, radial, axial), as the device streams. */
static void load_fixture(void)
{
	char path[1024];
	SF_INFO info = { 0 };
	SNDFILE *sf;
	int32_t buf[3];

	snprintf(path, sizeof(path), "%s/wheel_hammer_25k6.wav", GEN_DIR);
	sf = sf_open(path, SFM_READ, &info);
	assert_non_null(sf);
	assert_int_equal(info.channels, 3);
	sf_seek(sf, 25000, SEEK_SET);			/* from just before the second hit */
	for (int k = 0; k < FRAMES; k++) {
		assert_int_equal(sf_readf_int(sf, buf, 1), 1);
		raw[2 * k] = buf[1] >> 8;		/* radial, axial: 24-bit values */
		raw[2 * k + 1] = buf[2] >> 8;
	}
	sf_close(sf);
}

static void test_two_channels(void **s)
{
	(void)s;
	load_fixture();
	stream_and_check(2, "le");
	stream_and_check(2, "be");
	make_synthetic();				/* back to the synthetic extremes */
}

static void test_four_channels(void **s)
{
	(void)s;
	stream_and_check(4, "le");
}

static void test_big_endian_shifted(void **s)
{
	(void)s;
	stream_and_check(4, "be");
}

static void test_rate_the_device_cannot_do(void **s)
{
	static struct cfg c;
	struct sim sim = start_sim(2, "le", 100);
	struct drv *d = NULL;
	const char *err;
	int rc;

	(void)s;
	make_cfg(&c, sim.port, 2, 48000);
	h_stderr_begin();
	log_clear_error();
	rc = drv_open(&d, &c, false);
	err = h_stderr_end();
	assert_int_equal(rc, -EINVAL);
	assert_null(d);
	if (strstr(err, "48000") == NULL || strstr(err, "1652 12800 25600 51200") == NULL)
		fail_msg("message '%s' lacks the rate asked for or the rates available", err);
	/* the very message, for the client that asked for the session (daemon.c) */
	assert_non_null(strstr(log_last_error(), "cannot sample at 48000 Hz"));
	assert_non_null(strstr(log_last_error(), "it can do 1652 12800 25600 51200"));
	assert_non_null(strstr(err, log_last_error()));
	/* a device that is not there */
	snprintf(c.acq.device, sizeof(c.acq.device), "ad7768-1");
	c.acq.sample_rate = 51200;
	h_stderr_begin();
	rc = drv_open(&d, &c, false);
	err = h_stderr_end();
	assert_int_equal(rc, -ENODEV);
	assert_non_null(strstr(err, "ad7768-1"));
	stop_sim(sim);
	/* nobody listening */
	snprintf(c.acq.uri, sizeof(c.acq.uri), "ip:127.0.0.1:%d", sim.port);
	h_stderr_begin();
	rc = drv_open(&d, &c, false);
	h_stderr_end();
	assert_true(rc < 0);
}

static double mono_s(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/*
 * The device drops the connection in the buffer of frame 10000 and is
 * down for 0.6 s (a restart), then stalls in the buffer of frame 20000 for longer
 * than the timeout: each time the driver reports -ENOTCONN, reconnects by
 * itself, applies the rate again, and the stream resumes bit-exact with
 * the frames after the lost buffer (4096 frames each: 8192..12287 and
 * 16384..20479).
 */
static void test_drop_restart_stall(void **s)
{
	static struct cfg c;
	static float frames[4096 * 2];
	char *faults[] = { "--drop-at", "10000", "--down", "0.6", "--stall-at", "20000",
			   "--stall-for", "3", NULL };
	struct sim sim = start_sim_with(2, "le", 40000, faults);
	struct drv *d;
	int next = 0, losses = 0, wrong = -1;
	ssize_t bad_read = 0;
	double t_last = mono_s(), outage[2] = { 0, 0 };
	bool lost = false;
	const int32_t *counts;
	const char *err;

	(void)s;
	make_cfg(&c, sim.port, 2, 51200);
	assert_int_equal(drv_open(&d, &c, false), 0);
	assert_int_equal(drv_start(d), 0);
	h_stderr_begin();	/* the loop only records: cmocka's messages go to stderr */
	while (next < 24576 && wrong < 0 && losses <= 2) {
		ssize_t n = drv_read(d, frames, 4096);

		if (n == -ENOTCONN) {
			lost = true;
			continue;
		}
		if (n <= 0) {
			bad_read = n;
			break;
		}
		if (lost) {	/* the frames after a lost buffer */
			if (losses < 2)
				outage[losses] = mono_s() - t_last;	/* no data for this long */
			next = losses == 0 ? 12288 : 20480;
			losses++;
			lost = false;
		}
		wrong = first_wrong(&c, frames, n, next);
		counts = drv_get_raw(d);	/* the counts as delivered */
		for (ssize_t k = 0; k < n && wrong < 0; k++)
			if (counts == NULL || counts[2 * k] != raw[(size_t)(next + k) * 2 + 1])
				wrong = next + (int)k;
		next += (int)n;
		t_last = mono_s();
		if (next > (losses == 0 ? 8192 : losses == 1 ? 16384 : 40000))
			wrong = next;	/* a lost buffer was delivered */
	}
	err = h_stderr_end();
	if (wrong >= 0 || bad_read)
		fail_msg("frame %d wrong, or a read returned %zd; the log:\n%s", wrong, bad_read, err);
	if (strstr(err, "device lost") == NULL || strstr(err, "reconnected") == NULL)
		fail_msg("the log does not tell the loss and the reconnection:\n%s", err);
	print_message("outages: %.2f s, %.2f s\n", outage[0], outage[1]);
	assert_int_equal(losses, 2);
	assert_true(outage[0] >= 0.6);		/* refused while the device restarted */
	assert_true(outage[0] < 0.6 + 2.5);	/* capped backoff: no long wait after it is back */
	assert_true(outage[1] >= 1.9);		/* the stall is found by the 2 s timeout */
	assert_true(outage[1] < 2.0 + 2.5);
	assert_near(drv_get_rate(d), 51200, 0);
	drv_stop(d);
	drv_close(d);
	stop_sim(sim);
}

/*
 * impactd copied where no lib/impactd is beside it: --version says both
 * parts are missing, and --check-config of a live configuration names the
 * paths it tried and exits 1 (valid, but no session can run), not 0 as
 * for a device that is only away.
 */
static void test_without_the_part(void **s)
{
	char exe[600], conf[600], out[600], err[600], cmd[1400], *text;
	char *version[] = { exe, "--version", NULL };
	char *check[] = { exe, "--check-config", conf, NULL };
	FILE *f;

	(void)s;
	snprintf(exe, sizeof(exe), "%s/alone/bin/impactd", dir);
	snprintf(cmd, sizeof(cmd), "mkdir -p %s/alone/bin && cp %s/impactd %s", dir, BUILD_DIR, exe);
	assert_int_equal(system(cmd), 0);
	snprintf(out, sizeof(out), "%s/alone/out.txt", dir);
	snprintf(err, sizeof(err), "%s/alone/err.txt", dir);
	assert_int_equal(h_run(version, out, err), 0);
	text = h_slurp(out);
	if (!strstr(text, "parts: live driver (iio) MISSING, web page MISSING\n"))
		fail_msg("impactd --version alone: %s", text);
	free(text);
	snprintf(conf, sizeof(conf), "%s/alone/live.conf", dir);
	assert_non_null(f = fopen(conf, "w"));
	fprintf(f, "[acquisition]\ndriver = iio\nuri = ip:127.0.0.1:1\ndevice = adc\nsample_rate = 51200\n"
		   "[channel radial]\nindex = 0\nsensitivity_mv_g = 10\n[trigger]\nchannel = radial\n");
	fclose(f);
	assert_int_equal(h_run(check, out, err), 1);
	text = h_slurp(err);
	if (!strstr(text, "cannot load the iio part: ") ||
	    !strstr(text, "/alone/bin/../lib/impactd/iio.so") ||
	    !strstr(text, "valid, but a session cannot run with it") ||
	    strstr(text, "could not be reached"))
		fail_msg("--check-config without the part: %s", text);
	free(text);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_two_channels),
		cmocka_unit_test(test_four_channels),
		cmocka_unit_test(test_big_endian_shifted),
		cmocka_unit_test(test_rate_the_device_cannot_do),
		cmocka_unit_test(test_drop_restart_stall),
		cmocka_unit_test(test_without_the_part),
	};

	return cmocka_run_group_tests_name("iio", tests, setup, teardown);
}
