/*
 * test_install.c - `make install DESTDIR=... PREFIX=...` lays out exactly
 * the files it should, with their modes; the installed programs run, the
 * installed example configuration is the source's and is valid, the man
 * pages format without a warning, systemd-analyze verify passes on the
 * installed unit, a changed configuration in /etc survives a reinstall, and
 * `make uninstall` removes all but that configuration.
 */
#include "harness.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static const struct { const char *path; mode_t mode; const char *source; } layout[] = {
	{ "/opt/imp/sbin/impactd", 0755, NULL },
	{ "/opt/imp/bin/impactctl", 0755, NULL },
	{ "/opt/imp/share/man/man8/impactd.8", 0644, "docs/impactd.8" },
	{ "/opt/imp/share/man/man1/impactctl.1", 0644, "docs/impactctl.1" },
	{ "/opt/imp/share/doc/impactd/impactd.conf", 0644, "config/impactd.conf" },
	{ "/opt/imp/share/doc/impactd/schema.md", 0644, "docs/schema.md" },
	{ "/opt/imp/lib/systemd/system/impactd.service", 0644, NULL },
	{ "/opt/imp/lib/sysusers.d/impactd.conf", 0644, "systemd/impactd.sysusers" },
	{ "/opt/imp/lib/udev/rules.d/60-impactd-iio.rules", 0644, "systemd/60-impactd-iio.rules" },
	{ "/etc/impactd/impactd.conf", 0644, "config/impactd.conf" },
	{ "/opt/imp/share/impactd/www/index.html", 0644, "www/index.html" },
	{ "/opt/imp/share/impactd/www/app.js", 0644, "www/app.js" },
	{ "/opt/imp/share/impactd/www/uPlot.iife.min.js", 0644, "www/uPlot.iife.min.js" },
	{ "/opt/imp/share/impactd/www/uPlot.min.css", 0644, "www/uPlot.min.css" },
	{ "/opt/imp/share/impactd/www/uPlot.LICENSE", 0644, "www/uPlot.LICENSE" },
};
#define NFILES (sizeof(layout) / sizeof(layout[0]))

static int make(const char *dir, const char *target, const char *err)
{
	char c[1024], b[1024], d[1024];
	char *argv[] = { "/usr/bin/make", "--no-print-directory", "-s", "-C", c, b, d, "PREFIX=/opt/imp",
			 (char *)target, NULL };

	snprintf(c, sizeof(c), "%s", SRC_DIR);
	snprintf(b, sizeof(b), "B=%s", BUILD_DIR);	/* the tree this test was built in */
	snprintf(d, sizeof(d), "DESTDIR=%s", dir);
	return h_run(argv, NULL, err);
}

/* count the regular files under dir (find -type f) */
static int count_files(const char *dir, const char *tmp)
{
	char out[1024], *text;
	char *argv[] = { "/usr/bin/find", (char *)dir, "-type", "f", NULL };
	int n = 0;

	snprintf(out, sizeof(out), "%s/find.txt", tmp);
	assert_int_equal(h_run(argv, out, NULL), 0);
	text = h_slurp(out);
	for (char *p = text; p && *p; p++)
		n += *p == '\n';
	free(text);
	return n;
}

static void test_install_layout(void **s)
{
	const char *tmp = h_tmpdir();
	char dest[512], path[1024], err[1024], out[1024];

	(void)s;
	/* a make run inside `make check` must not inherit its flags */
	unsetenv("MAKEFLAGS");
	unsetenv("MFLAGS");
	unsetenv("MAKELEVEL");
	snprintf(dest, sizeof(dest), "%s/stage", tmp);
	snprintf(err, sizeof(err), "%s/make.err", tmp);
	if (make(dest, "install", err) != 0)
		fail_msg("make install failed: %s", h_slurp(err));

	for (size_t i = 0; i < NFILES; i++) {
		struct stat st;

		snprintf(path, sizeof(path), "%s%s", dest, layout[i].path);
		if (stat(path, &st) != 0)
			fail_msg("%s is not installed", layout[i].path);
		assert_true(S_ISREG(st.st_mode));
		if ((st.st_mode & 07777) != layout[i].mode)
			fail_msg("%s: mode %o, expected %o", layout[i].path, st.st_mode & 07777,
				 layout[i].mode);
		if (layout[i].source) {
			char src[1024], *a, *b;

			snprintf(src, sizeof(src), "%s/%s", SRC_DIR, layout[i].source);
			a = h_slurp(src), b = h_slurp(path);
			assert_non_null(a);
			assert_non_null(b);
			assert_string_equal(a, b);
			free(a), free(b);
		}
	}
	assert_int_equal(count_files(dest, tmp), (int)NFILES);	/* nothing else */

	/* the installed programs run; the installed configuration is valid */
	{
		char exe[1024], conf[1024], *text;
		char *version[] = { exe, "--version", NULL };
		char *check[] = { exe, "--check-config", conf, NULL };

		snprintf(exe, sizeof(exe), "%s/opt/imp/sbin/impactd", dest);
		snprintf(conf, sizeof(conf), "%s/opt/imp/share/doc/impactd/impactd.conf", dest);
		snprintf(out, sizeof(out), "%s/out.txt", tmp);
		assert_int_equal(h_run(version, out, NULL), 0);
		text = h_slurp(out);
		assert_non_null(strstr(text, "impactd 0.1.0"));
		free(text);
		assert_int_equal(h_run(check, out, err), 0);
		text = h_slurp(out);
		assert_non_null(strstr(text, "configuration is valid"));
		free(text);
		snprintf(exe, sizeof(exe), "%s/opt/imp/bin/impactctl", dest);
		assert_int_equal(h_run(version, out, NULL), 0);
		text = h_slurp(out);
		assert_non_null(strstr(text, "impactctl 0.1.0"));
		free(text);
	}

	/* the man pages format cleanly: groff's warnings all on, none given */
	for (size_t i = 2; i < 4; i++) {
		char *argv[] = { "/usr/bin/groff", "-man", "-ww", "-z", path, NULL };
		char *text;

		snprintf(path, sizeof(path), "%s%s", dest, layout[i].path);
		assert_int_equal(h_run(argv, NULL, err), 0);
		text = h_slurp(err);
		if (text && text[0])
			fail_msg("%s: %s", layout[i].path, text);
		free(text);
	}

	/* the unit: ExecStart names the installed binary; systemd-analyze verify
	 * passes on it (pointed at the staged binary and man pages) */
	{
		char unit[1024], copy[1024], env[1100], *text, *at;
		char *argv[] = { "/usr/bin/systemd-analyze", "verify", copy, NULL };
		FILE *f;

		snprintf(unit, sizeof(unit), "%s/opt/imp/lib/systemd/system/impactd.service", dest);
		text = h_slurp(unit);
		assert_non_null(at = strstr(text, "ExecStart=/opt/imp/sbin/impactd --config "));
		assert_non_null(strstr(text, "Type=notify"));
		assert_non_null(strstr(text, "DynamicUser=yes"));
		assert_non_null(strstr(text, "DeviceAllow=char-iio rw"));
		assert_null(strstr(text, "@SBINDIR@"));
		snprintf(copy, sizeof(copy), "%s/impactd.service", tmp);
		f = fopen(copy, "w");
		fwrite(text, 1, (size_t)(at - text), f);
		fprintf(f, "ExecStart=%s/opt/imp/sbin/impactd", dest);
		fputs(at + strlen("ExecStart=/opt/imp/sbin/impactd"), f);
		fclose(f);
		free(text);
		snprintf(env, sizeof(env), "%s/opt/imp/share/man", dest);
		setenv("MANPATH", env, 1);
		if (h_run(argv, out, err) != 0)
			fail_msg("systemd-analyze verify: %s", h_slurp(err));
		text = h_slurp(err);
		if (text && text[0])
			fail_msg("systemd-analyze verify warns: %s", text);
		free(text);
		unsetenv("MANPATH");
	}

	/* the administrator's configuration survives a reinstall and an uninstall */
	snprintf(path, sizeof(path), "%s/etc/impactd/impactd.conf", dest);
	{
		FILE *f = fopen(path, "a");
		char *text;

		fputs("# changed by the administrator\n", f);
		fclose(f);
		if (make(dest, "install", err) != 0)
			fail_msg("make install failed: %s", h_slurp(err));
		text = h_slurp(path);
		assert_non_null(strstr(text, "# changed by the administrator"));
		free(text);
	}
	if (make(dest, "uninstall", err) != 0)
		fail_msg("make uninstall failed: %s", h_slurp(err));
	assert_int_equal(count_files(dest, tmp), 1);
	assert_true(h_exists(path));
	h_rmdir(tmp);
}

/*
 * The man page and the program agree: every command impactctl help lists
 * is described, and each item of a list is tagged on one line (a .TP tag
 * is the next line only: a tag spread over lines puts its options in the
 * description).
 */
static void test_man_page_commands(void **s)
{
	char path[700], out[700], exe[512], *man, *help;
	char *argv[] = { exe, "help", NULL };
	int tags = 0, named = 0;

	(void)s;
	snprintf(path, sizeof(path), "%s/docs/impactctl.1", SRC_DIR);
	snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
	snprintf(out, sizeof(out), "%s/help.txt", h_tmpdir());
	assert_non_null(man = h_slurp(path));
	assert_int_equal(h_run(argv, out, NULL), 0);
	assert_non_null(help = h_slurp(out));
	for (const char *p = man; (p = strstr(p, "\n.TP\n")) != NULL; p += 4) {
		const char *tag = p + 5, *next = strchr(tag, '\n') + 1;

		tags++;
		if (strncmp(next, ".RB [", 5) == 0 || strncmp(next, ".IR ", 4) == 0 ||
		    strncmp(next, ".BR [", 5) == 0 || strncmp(next, ".RI ", 4) == 0)
			fail_msg("a tag spread over lines: %.*s%.*s", (int)(next - tag), tag,
				 (int)strcspn(next, "\n"), next);
	}
	for (const char *l = help; (l = strstr(l, "\n  ")) != NULL; l += 3) {
		char word[32], name[64], pat[3][80];
		size_t n = 0;

		if (sscanf(l + 3, "%31[a-z-]", word) != 1)
			continue;
		for (const char *w = word; *w; w++) {	/* troff's hyphen is \- */
			if (*w == '-')
				name[n++] = '\\';
			name[n++] = *w;
		}
		name[n] = '\0';
		snprintf(pat[0], sizeof(pat[0]), "\\fB%s", name);
		snprintf(pat[1], sizeof(pat[1]), ".B %s", name);
		snprintf(pat[2], sizeof(pat[2]), ".BI %s ", name);
		if (!strstr(man, pat[0]) && !strstr(man, pat[1]) && !strstr(man, pat[2]))
			fail_msg("impactctl %s is not in the man page", name);
		named++;
	}
	assert_true(tags > 15 && named > 25);
	free(man);
	free(help);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_install_layout),
		cmocka_unit_test(test_man_page_commands),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
