/*
 * test_iio.c - the libiio driver against a loopback device simulator
 * (tests/fake_iiod.py, which speaks libiio 0.24's iiod protocol on
 * 127.0.0.1): the real libiio client streams known 24-bit samples, which
 * must come out bit-exact in physical units, for 2 and 4 channels, in the
 * little- and big-endian scan formats; the sample rate is read back, and a
 * rate the device cannot do is an error listing the rates it can.
 */
#include "harness.h"

#include "cfg.h"
#include "drv.h"

#include <errno.h>
#include <fcntl.h>
#include <signal.h>
#include <sndfile.h>
#include <spawn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/wait.h>
#include <unistd.h>

extern char **environ;

#define FRAMES 20000

static const char *dir;
static int32_t raw[FRAMES * 4];

struct sim {
	pid_t pid;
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

static struct sim start_sim(int nch, const char *fmt, int frames)
{
	char data[600], nchs[8], py[1024];
	char *argv[] = { "/usr/bin/python3", py, "--channels", nchs, "--data", data, "--format",
			 (char *)fmt, NULL };
	posix_spawn_file_actions_t fa;
	struct sim s = { 0, 0 };
	int fd[2];
	char line[32] = "";
	FILE *f;

	snprintf(py, sizeof(py), "%s/../tests/fake_iiod.py", FIXTURE_DIR);
	snprintf(nchs, sizeof(nchs), "%d", nch);
	snprintf(data, sizeof(data), "%s/raw%d.bin", dir, nch);
	f = fopen(data, "wb");
	assert_non_null(f);
	assert_int_equal(fwrite(raw, sizeof(int32_t), (size_t)(frames * nch), f), (size_t)(frames * nch));
	fclose(f);
	assert_int_equal(pipe(fd), 0);
	posix_spawn_file_actions_init(&fa);
	posix_spawn_file_actions_adddup2(&fa, fd[1], 1);
	posix_spawn_file_actions_addclose(&fa, fd[0]);
	if (posix_spawn(&s.pid, argv[0], &fa, NULL, argv, environ) != 0)
		fail_msg("cannot start %s", py);
	posix_spawn_file_actions_destroy(&fa);
	close(fd[1]);
	f = fdopen(fd[0], "r");
	if (fgets(line, sizeof(line), f) == NULL)
		fail_msg("the simulator did not start");
	fclose(f);
	s.port = atoi(line);
	assert_true(s.port > 0);
	return s;
}

static void stop_sim(struct sim s)
{
	int st;

	kill(s.pid, SIGTERM);
	waitpid(s.pid, &st, 0);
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

static void stream_and_check(int nch, const char *fmt)
{
	static struct cfg c;
	static float frames[4096 * 4];
	struct sim s = start_sim(nch, fmt, FRAMES);
	struct drv *d;
	int got = 0;

	make_cfg(&c, s.port, nch, 51200);
	assert_int_equal(drv_open(&d, &c, false), 0);
	assert_near(drv_get_rate(d), 51200, 0);		/* read back from the device */
	assert_int_equal(drv_start(d), 0);
	while (got < FRAMES - 4096) {			/* the device stalls after its data */
		ssize_t n = drv_read(d, frames, 4096);

		assert_true(n > 0);
		for (ssize_t k = 0; k < n; k++)
			for (int ch = 0; ch < nch; ch++) {
				int32_t r = raw[(size_t)(got + k) * (size_t)nch + (size_t)c.ch[ch].index];
				float want = (float)((double)r * (0.000596046 / 1000.0 *
							  cfg_channel_units_per_volt(&c.ch[ch])));

				if (memcmp(&frames[k * nch + ch], &want, sizeof(float)) != 0)
					fail_msg("%s, %d channels: frame %d channel %d: %.9g, expected %.9g",
						 fmt, nch, got + (int)k, ch, frames[k * nch + ch], want);
			}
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
	rc = drv_open(&d, &c, false);
	err = h_stderr_end();
	assert_int_equal(rc, -EINVAL);
	assert_null(d);
	if (strstr(err, "48000") == NULL || strstr(err, "1652 12800 25600 51200") == NULL)
		fail_msg("message '%s' lacks the rate asked for or the rates available", err);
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

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_two_channels),
		cmocka_unit_test(test_four_channels),
		cmocka_unit_test(test_big_endian_shifted),
		cmocka_unit_test(test_rate_the_device_cannot_do),
	};

	return cmocka_run_group_tests_name("iio", tests, setup, teardown);
}
