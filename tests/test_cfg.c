/*
 * test_cfg.c - configuration: defaults, the shipped file, errors with
 * file:line:key, overrides, and the snapshot round trip.
 */
#include "harness.h"

#include "cfg.h"

#include <errno.h>
#include <stdbool.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static const char *write_conf(const char *text)
{
	static char path[256];
	FILE *f;

	snprintf(path, sizeof(path), "/tmp/impactd-cfg-%d.conf", (int)getpid());
	f = fopen(path, "w");
	assert_non_null(f);
	fputs(text, f);
	fclose(f);
	return path;
}

/* Load text; expect -EINVAL and a message containing every needle. */
static void expect_error(const char *text, const char *n1, const char *n2)
{
	static struct cfg c;
	const char *path = write_conf(text), *err;
	int rc;

	h_stderr_begin();
	rc = cfg_load(&c, path);
	err = h_stderr_end();
	unlink(path);
	assert_int_equal(rc, -EINVAL);
	if (strstr(err, n1) == NULL || (n2 && strstr(err, n2) == NULL))
		fail_msg("error message '%s' lacks '%s' / '%s'", err, n1, n2 ? n2 : "");
}

static void test_defaults(void **s)
{
	struct cfg c;

	(void)s;
	assert_int_equal(cfg_defaults(&c), 0);
	assert_int_equal(c.nch, 2);
	assert_string_equal(c.ch[0].name, "radial");
	assert_int_equal(c.ch[0].index, 0);
	assert_string_equal(c.ch[1].name, "axial");
	assert_int_equal(c.ch[1].index, 1);
	assert_near(c.ch[0].sensitivity, 10.0, 0);
	assert_near(c.acq.range_v, 5.0, 0);
	assert_int_equal(c.trig.ch, 0);
	assert_int_equal(c.force_ch, -1);
	/* 10 mV/g: 1 V is 100 g */
	assert_near(cfg_channel_units_per_volt(&c.ch[0]), 100.0 * CFG_G0, 1e-9);
}

/* The shipped config/impactd.conf is the embedded default, key for key. */
static void test_shipped_file_is_the_default(void **s)
{
	static struct cfg a, b;
	static char ta[16384], tb[16384];
	char path[512];

	(void)s;
	snprintf(path, sizeof(path), "%s/../config/impactd.conf", FIXTURE_DIR);
	assert_int_equal(cfg_load(&a, path), 0);
	cfg_defaults(&b);
	assert_true(cfg_format(&a, ta, sizeof(ta)) > 0);
	assert_true(cfg_format(&b, tb, sizeof(tb)) > 0);
	assert_string_equal(ta, tb);
}

/*
 * Every key of the key table is in the shipped file, in its section: set
 * ("key = value") or, for a key whose default is empty, shown commented
 * ("#key = example"). Read as text, line by line, independently of cfg.
 */
static void test_shipped_file_lists_every_key(void **s)
{
	char path[512], *text, sec[64] = "";
	const char *ksec, *kname;
	size_t nkeys = 0, found = 0;

	(void)s;
	snprintf(path, sizeof(path), "%s/../config/impactd.conf", FIXTURE_DIR);
	assert_non_null(text = h_slurp(path));
	for (size_t i = 0; cfg_key(i, &ksec, &kname) == 0; i++, nkeys++) {
		bool here = false;

		sec[0] = '\0';
		for (char *line = text; *line;) {
			char *end = strchr(line, '\n'), *p = line, key[64];
			size_t n;

			if (end)
				*end = '\0';
			if (*p == '[')
				sscanf(p, "[%63[^]]", sec);
			if (*p == '#')
				p++;
			n = strcspn(p, " =");
			if (n < sizeof(key) && strcmp(sec, ksec) == 0 && strstr(p + n, "=") == p + n + strspn(p + n, " ")) {
				memcpy(key, p, n);
				key[n] = '\0';
				here |= strcmp(key, kname) == 0;
			}
			if (end)
				*end = '\n';
			line = end ? end + 1 : line + strlen(line);
		}
		if (!here)
			fail_msg("config/impactd.conf lacks [%s] %s", ksec, kname);
		found++;
	}
	assert_true(nkeys > 30);	/* the table is the one cfg parses with */
	assert_int_equal(found, nkeys);
	free(text);
}

static void test_force_channel_is_default_trigger(void **s)
{
	static struct cfg c;
	const char *p = write_conf("[channel acc]\nindex = 1\nsensitivity_mv_g = 100\n"
				   "[channel hammer]\nindex = 0\nsensitivity_mv_n = 2.25\n");

	(void)s;
	assert_int_equal(cfg_load(&c, p), 0);
	unlink(p);
	assert_int_equal(c.nch, 2);		/* the file's channels replace the defaults */
	assert_int_equal(c.force_ch, 1);
	assert_int_equal(c.trig.ch, 1);
	assert_int_equal(c.ch[1].kind, CFG_CHAN_FORCE);
	assert_near(cfg_channel_units_per_volt(&c.ch[1]), 1000.0 / 2.25, 1e-9);
}

static void test_errors_name_file_line_key(void **s)
{
	(void)s;
	expect_error("[analysis]\n\nblock = -5\n", ":3:", "block");
	expect_error("[trigger]\nlevel = abc\n", ":2:", "'abc' is not a number");
	expect_error("[analysis]\nwindow = hann\n", ":2:", "window");
	expect_error("[analysis]\nblocksize = 1024\n", ":2:", "unknown key");
	expect_error("[acquisiton]\nsample_rate = 1\n", ":2:", "unknown section");
	expect_error("[trigger]\nlevel = 0\n", ":2:", "out of range");
	expect_error("[analysis]\nblock = 1001\n", "block", "even");
	expect_error("[analysis]\nfmax = 30000\n", ":2:", "Nyquist");
	expect_error("[analysis]\nfmin = 6000\n", "fmin", "below fmax");
	expect_error("[trigger]\nchannel = hammer\n", ":2:", "no channel named 'hammer'");
	expect_error("[trigger]\npretrigger = 0.5\n", ":2:", "pretrigger");
	expect_error("[channel a]\nindex = 0\nsensitivity_mv_g = 10\n"
		     "[channel b]\nindex = 0\nsensitivity_mv_g = 10\n", "[channel b]", "already used");
	expect_error("[channel a]\nindex = 0\n", "[channel a]", "sensitivity");
	expect_error("[channel a]\nindex = 0\nsensitivity_mv_g = 10\nsensitivity_mv_n = 1\n", ":4:",
		     "not both");
	expect_error("[channel f]\nindex = 0\nsensitivity_mv_n = 1\n", "no accelerometer", NULL);
	expect_error("[wheel]\npoisson_ratio = 0.7\n", ":2:", "poisson_ratio");
	expect_error("[wheel]\nmodes = 1\n", ":2:", "modes");
	expect_error("[wheel]\nradius = -0.4\n", ":2:", "radius");
	expect_error("[wheel]\n\ntread_thickness = 0\n", ":3:", "tread_thickness");
	expect_error("[wheel]\nhub_mass = -1\n", ":2:", "hub_mass");
	expect_error("[wheel]\nweb_thickness = thin\n", ":2:", "web_thickness");
	expect_error("just text\n", ":1:", "syntax");
}

/*
 * What libinih would take silently is refused with FILE:LINE: empty paths,
 * sections and keys given twice, indented lines (multi-line values), lines
 * over the limit; a default fmax too high for the rate names the rate.
 */
static void test_refusals_name_the_line(void **s)
{
	static char huge[5000];

	(void)s;
	expect_error("[store]\ndb =\n", ":2:", "[store] db: must not be empty");
	expect_error("[store]\ndb =   \n", ":2:", "[store] db: must not be empty");
	expect_error("[daemon]\nsocket =\n", ":2:", "[daemon] socket: must not be empty");
	expect_error("[daemon]\nrecord_dir =\n", ":2:", "[daemon] record_dir: must not be empty");
	expect_error("[analysis]\nblock = 1024\n\n[analysis]\nblock = 2048\n", ":4:",
		     "[analysis] again (it was opened at line 1)");
	expect_error("[analysis]\nblock = 1024\nblock = 2048\n", ":3:",
		     "[analysis] block: set again (first at line 2)");
	expect_error("[channel a]\nindex = 0\nsensitivity_mv_g = 10\n[channel a]\nindex = 1\n", ":4:",
		     "[channel a] again");
	expect_error("[store]\ndb = a.db\n  b.db\n", ":3:", "an indented line");
	expect_error("[acquisition]\nsample_rate = 1\n", ":2:",
		     "[acquisition] sample_rate: 1 Hz: its Nyquist frequency");
	{	/* 16 channels of 2^20 frames: 16 Mi samples a record, beyond the bound */
		static char many[4096];
		size_t n = (size_t)snprintf(many, sizeof(many), "[analysis]\nblock = 1048576\n");

		for (int i = 0; i < 16; i++)
			n += (size_t)snprintf(many + n, sizeof(many) - n,
					      "[channel c%d]\nindex = %d\nsensitivity_mv_g = 10\n", i, i);
		expect_error(many, ":2:", "[analysis] block: 1048576 frames x 16 channels is 16777216 samples");
	}
	memset(huge, 'x', sizeof(huge) - 1);
	memcpy(huge, "# ", 2);
	expect_error(huge, ":1:", "line longer than 4096 bytes");
}

/*
 * A line longer than libinih's buffer is never split: a long comment ending
 * in "block = 64" sets nothing, and a long path is taken whole.
 */
static void test_long_lines_are_whole(void **s)
{
	static struct cfg c;
	static char text[4096], path[1001];
	const char *p;

	(void)s;
	memset(path, 'p', sizeof(path) - 1);
	path[0] = '/';
	snprintf(text, sizeof(text), "[analysis]\n# %0250d block = 64\nfmax = 4000\n"
		 "[store]\ndb = %s   ; a comment after it\n", 0, path);
	p = write_conf(text);
	assert_int_equal(cfg_load(&c, p), 0);
	unlink(p);
	assert_int_equal(c.an.block, 32768);	/* the default: the comment set nothing */
	assert_near(c.an.fmax, 4000, 0);
	assert_string_equal(c.store.db, path);
	/* the line after a long one is counted right */
	snprintf(text, sizeof(text), "[analysis]\n# %0250d\nfmax = abc\n", 0);
	expect_error(text, ":3:", "fmax");
}

/* Only a regular file is read: a directory, a device, a FIFO are refused at once. */
static void test_only_regular_files(void **s)
{
	static struct cfg c;
	const char *dir = h_tmpdir();
	char fifo[600], link[600];
	const char *err;

	(void)s;
	h_stderr_begin();
	assert_int_equal(cfg_load(&c, dir), -EISDIR);
	err = h_stderr_end();
	assert_non_null(strstr(err, "is a directory"));

	h_stderr_begin();
	assert_int_equal(cfg_load(&c, "/dev/zero"), -EINVAL);
	err = h_stderr_end();
	assert_non_null(strstr(err, "/dev/zero: not a regular file"));

	snprintf(link, sizeof(link), "%s/zero.conf", dir);
	assert_int_equal(symlink("/dev/zero", link), 0);
	h_stderr_begin();
	assert_int_equal(cfg_load(&c, link), -EINVAL);
	err = h_stderr_end();
	assert_non_null(strstr(err, "not a regular file"));

	snprintf(fifo, sizeof(fifo), "%s/f.fifo", dir);
	assert_int_equal(mkfifo(fifo, 0600), 0);
	h_stderr_begin();
	assert_int_equal(cfg_load(&c, fifo), -EINVAL);	/* at once: no writer is waited for */
	err = h_stderr_end();
	assert_non_null(strstr(err, "not a regular file"));
	h_rmdir(dir);
}

/* The system's side: a socket group that does not exist is named with its line. */
static void test_check_system(void **s)
{
	static struct cfg c;
	const char *p, *err;

	(void)s;
	p = write_conf("[daemon]\nsocket_group = no-such-group-here\n");
	assert_int_equal(cfg_load(&c, p), 0);	/* valid as text */
	h_stderr_begin();
	assert_int_equal(cfg_check_system(&c), -EINVAL);
	err = h_stderr_end();
	assert_non_null(strstr(err, ":2: [daemon] socket_group: no group named 'no-such-group-here'"));
	unlink(p);
	p = write_conf("[daemon]\nsocket_group = root\n");
	assert_int_equal(cfg_load(&c, p), 0);
	assert_int_equal(cfg_check_system(&c), 0);
	unlink(p);
}

static void test_missing_file(void **s)
{
	static struct cfg c;
	const char *err;
	int rc;

	(void)s;
	h_stderr_begin();
	rc = cfg_load(&c, "/nonexistent/impactd.conf");
	err = h_stderr_end();
	assert_int_equal(rc, -ENOENT);
	assert_non_null(strstr(err, "/nonexistent/impactd.conf"));
}

static void test_set_override(void **s)
{
	static struct cfg c;

	(void)s;
	cfg_defaults(&c);
	assert_int_equal(cfg_set(&c, "analysis.window=rect"), 0);
	assert_int_equal(c.an.window, CFG_WIN_RECT);
	assert_int_equal(cfg_set(&c, "channel axial.sensitivity_mv_g=98.5"), 0);
	assert_near(c.ch[1].sensitivity, 98.5, 0);
	assert_int_equal(c.nch, 2);
	h_stderr_begin();
	assert_int_equal(cfg_set(&c, "analysis.block=abc"), -EINVAL);
	assert_int_equal(cfg_set(&c, "nodot=1"), -EINVAL);
	h_stderr_end();
}

/* cfg_format output loads back to the same configuration. */
static void test_format_round_trip(void **s)
{
	static struct cfg a, b;
	static char ta[16384], tb[16384];
	const char *p = write_conf("[acquisition]\nsample_rate = 25600\nrange_v = 10\n"
				   "[channel z]\nindex = 2\nsensitivity_mv_g = 100.25\n"
				   "[channel h]\nindex = 0\nsensitivity_mv_n = 2.25\n"
				   "[analysis]\nblock = 8192\nwindow = rect\nfmax = 9000\naverages = 5\n"
				   "[wheel]\nradius = 0.46\n");

	(void)s;
	assert_int_equal(cfg_load(&a, p), 0);
	assert_true(cfg_format(&a, ta, sizeof(ta)) > 0);
	unlink(p);
	p = write_conf(ta);
	assert_int_equal(cfg_load(&b, p), 0);
	unlink(p);
	assert_true(cfg_format(&b, tb, sizeof(tb)) > 0);
	assert_string_equal(ta, tb);
	assert_near(b.acq.sample_rate, 25600, 0);
	assert_near(b.wheel.radius, 0.46, 0);
	assert_int_equal(b.an.averages, 5);
	assert_int_equal(b.force_ch, 1);
	/* too small a buffer is reported, not truncated silently */
	assert_int_equal(cfg_format(&a, ta, 16), -ENOSPC);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_defaults),
		cmocka_unit_test(test_shipped_file_is_the_default),
		cmocka_unit_test(test_shipped_file_lists_every_key),
		cmocka_unit_test(test_force_channel_is_default_trigger),
		cmocka_unit_test(test_errors_name_file_line_key),
		cmocka_unit_test(test_missing_file),
		cmocka_unit_test(test_refusals_name_the_line),
		cmocka_unit_test(test_long_lines_are_whole),
		cmocka_unit_test(test_only_regular_files),
		cmocka_unit_test(test_check_system),
		cmocka_unit_test(test_set_override),
		cmocka_unit_test(test_format_round_trip),
	};

	return cmocka_run_group_tests_name("cfg", tests, NULL, NULL);
}
