/*
 * test_install.c - `make install DESTDIR=... PREFIX=...` lays out exactly
 * the files it should, with their modes; the installed programs run, the
 * installed example configuration is the source's and is valid, the man
 * pages format without a warning, systemd-analyze verify passes on the
 * installed unit, a changed configuration in /etc survives a reinstall, and
 * `make uninstall` removes all but that configuration. And the service as
 * its unit runs it (as root only: it takes other users' ids): its user and
 * groups made by systemd-sysusers from the installed file, its state
 * directory at the unit's mode, impactd under its user and umask; while a
 * replay writes, a second user in the group impactd reads the database
 * with impactctl and sqlite3, and a user outside it cannot.
 */
#include "harness.h"

#include <grp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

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
	{ "/etc/impactd/impactd.conf", 0644, "config/impactd.system.conf" },
	{ "/opt/imp/share/impactd/www/index.html", 0644, "www/index.html" },
	{ "/opt/imp/share/impactd/www/app.js", 0644, "www/app.js" },
	{ "/opt/imp/share/impactd/www/uPlot.iife.min.js", 0644, "www/uPlot.iife.min.js" },
	{ "/opt/imp/share/impactd/www/uPlot.min.css", 0644, "www/uPlot.min.css" },
	{ "/opt/imp/share/impactd/www/uPlot.LICENSE", 0644, "www/uPlot.LICENSE" },
	{ "/opt/imp/lib/impactd/iio.so", 0644, NULL },
	{ "/opt/imp/lib/impactd/web.so", 0644, NULL },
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
		/* the installed program finds its installed parts, not the build tree's */
		if (!strstr(text, "parts: live driver (iio) ok, web page ok\n"))
			fail_msg("impactd --version: %s", text);
		free(text);
		{	/* and maps their libraries only then: neither is the program's own */
			char *readelf[] = { "/usr/bin/readelf", "-d", exe, NULL };

			assert_int_equal(h_run(readelf, out, NULL), 0);
			text = h_slurp(out);
			assert_non_null(strstr(text, "(NEEDED)"));
			if (strstr(text, "libiio") || strstr(text, "libmicrohttpd"))
				fail_msg("impactd links what its parts load: %s", text);
			free(text);
		}
		/* the reference copy is the defaults: valid, but replay with no file runs no session */
		assert_int_equal(h_run(check, out, err), 1);
		text = h_slurp(err);
		assert_non_null(strstr(text, "[acquisition] driver: replay, with no [acquisition] file"));
		free(text);
		/*
		 * The system's is an iio template: a session needs its device
		 * named. Its socket group is the one systemd-sysusers makes;
		 * where it has not run, that is said first.
		 */
		snprintf(conf, sizeof(conf), "%s/etc/impactd/impactd.conf", dest);
		if (getgrnam("impactd") == NULL) {
			char *t;
			FILE *f;

			assert_int_equal(h_run(check, out, err), 2);
			text = h_slurp(err);
			assert_non_null(strstr(text, "[daemon] socket_group: no group named 'impactd' on this system"));
			free(text);
			text = h_slurp(conf);
			assert_non_null(t = strstr(text, "socket_group = impactd\n"));
			snprintf(conf, sizeof(conf), "%s/template.conf", tmp);
			f = fopen(conf, "w");
			fprintf(f, "%.*ssocket_group =\n%s", (int)(t - text), text, t + strlen("socket_group = impactd\n"));
			fclose(f);
			free(text);
		}
		assert_int_equal(h_run(check, out, err), 1);
		text = h_slurp(err);
		if (!strstr(text, ".conf: [acquisition] device: needed with driver = iio"))
			fail_msg("--check-config of the installed template: %s", text);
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
		assert_null(strstr(text, "DynamicUser="));	/* its files belong to a user people share a group with */
		assert_non_null(strstr(text, "\nUser=impactd\nGroup=impactd\nSupplementaryGroups=iio\n"));
		assert_non_null(strstr(text, "\nStateDirectoryMode=0750\n"));
		assert_non_null(strstr(text, "\nUMask=0027\n"));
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

/* The value of KEY=value on its own line of text, into out [len]; "" when absent. */
static void unit_value(const char *text, const char *key, char *out, size_t len)
{
	char pat[64];
	const char *p;

	snprintf(pat, sizeof(pat), "\n%s=", key);
	out[0] = '\0';
	if ((p = strstr(text, pat)) != NULL)
		snprintf(out, len, "%.*s", (int)strcspn(p + strlen(pat), "\n"), p + strlen(pat));
}

/* uid and gid of name in the passwd file at path (-1 when absent). */
static void passwd_ids(const char *path, const char *name, long *uid, long *gid)
{
	char *text = h_slurp(path), pat[64];

	*uid = *gid = -1;
	snprintf(pat, sizeof(pat), "%s:x:", name);
	for (char *line = text; line && *line; line = strchr(line, '\n') ? strchr(line, '\n') + 1 : NULL)
		if (strncmp(line, pat, strlen(pat)) == 0)
			sscanf(line + strlen(pat), "%ld:%ld:", uid, gid);
	free(text);
}

/* argv as uid:gid with the supplementary groups (a list for setpriv, "" for none), umask 0027. */
static int as_user(long uid, long gid, const char *groups, const char *out, const char *err, char *const *argv)
{
	char *cmd[32] = { "/usr/bin/setpriv" }, u[32], g[32], gr[64], line[4096] = "umask 0027; exec";
	int n = 1;

	snprintf(u, sizeof(u), "--reuid=%ld", uid);
	snprintf(g, sizeof(g), "--regid=%ld", gid);
	snprintf(gr, sizeof(gr), "--groups=%s", groups);
	cmd[n++] = u;
	cmd[n++] = g;
	cmd[n++] = groups[0] ? gr : "--clear-groups";
	cmd[n++] = "/bin/sh";
	cmd[n++] = "-c";
	for (int i = 0; argv[i]; i++)
		snprintf(line + strlen(line), sizeof(line) - strlen(line), " '%s'", argv[i]);
	cmd[n++] = line;
	cmd[n] = NULL;
	return h_run(cmd, out, err);
}

static void assert_mode(const char *path, mode_t mode, long uid, long gid)
{
	struct stat st;

	if (stat(path, &st) != 0)
		fail_msg("%s does not exist", path);
	if ((st.st_mode & 07777) != mode || (long)st.st_uid != uid || (long)st.st_gid != gid)
		fail_msg("%s: mode %o, %ld:%ld; expected %o, %ld:%ld", path, st.st_mode & 07777,
			 (long)st.st_uid, (long)st.st_gid, mode, uid, gid);
}

static void test_service_readers(void **s)
{
	const char *tmp = h_tmpdir();
	char dest[512], unit[1024], val[256], path[1200], err[1024], out[1024], state[1024], db[1100];
	char exe[1024], ctl[1024], fix[1024], conf[1024], *text;
	long uid, gid, tech = 61234, other = 61235;
	int pid, status, reads = 0;

	(void)s;
	if (geteuid() != 0 || access("/usr/bin/setpriv", X_OK) != 0 || access("/usr/bin/sqlite3", X_OK) != 0) {
		printf("    skipped: needs root, setpriv and sqlite3 to run as the service's users\n");
		skip();
	}
	unsetenv("MAKEFLAGS");
	unsetenv("MFLAGS");
	unsetenv("MAKELEVEL");
	chmod(tmp, 0711);	/* the service's user and the technician reach what is inside */
	snprintf(dest, sizeof(dest), "%s/stage", tmp);
	snprintf(err, sizeof(err), "%s/make.err", tmp);
	snprintf(out, sizeof(out), "%s/out.txt", tmp);
	if (make(dest, "install", err) != 0)
		fail_msg("make install failed: %s", h_slurp(err));

	/* the user and groups, as systemd-sysusers makes them from the installed file */
	{
		char root[1100], file[1100];
		char *argv[] = { "/usr/bin/systemd-sysusers", root, file, NULL };

		snprintf(root, sizeof(root), "--root=%s", dest);
		snprintf(file, sizeof(file), "%s/opt/imp/lib/sysusers.d/impactd.conf", dest);
		if (h_run(argv, out, err) != 0)
			fail_msg("systemd-sysusers: %s", h_slurp(err));
		snprintf(path, sizeof(path), "%s/etc/passwd", dest);
		passwd_ids(path, "impactd", &uid, &gid);
		assert_true(uid > 0 && uid < 1000);	/* a system user, with its own group */
		snprintf(path, sizeof(path), "%s/etc/group", dest);
		text = h_slurp(path);
		if (!strstr(text, "impactd:x:") || !strstr(text, "iio:x:") || !strstr(text, ":impactd\n"))
			fail_msg("the group iio does not hold impactd: %s", text);
		free(text);
	}

	/* the unit's user, umask and state directory mode */
	snprintf(unit, sizeof(unit), "%s/opt/imp/lib/systemd/system/impactd.service", dest);
	text = h_slurp(unit);
	unit_value(text, "User", val, sizeof(val));
	assert_string_equal(val, "impactd");
	unit_value(text, "Group", val, sizeof(val));
	assert_string_equal(val, "impactd");
	unit_value(text, "UMask", val, sizeof(val));
	assert_string_equal(val, "0027");	/* as_user's */
	unit_value(text, "StateDirectoryMode", val, sizeof(val));
	free(text);
	snprintf(state, sizeof(state), "%s/state", tmp);
	mkdir(state, (mode_t)strtol(val, NULL, 8));
	chmod(state, (mode_t)strtol(val, NULL, 8));
	assert_int_equal(chown(state, (uid_t)uid, (gid_t)gid), 0);
	snprintf(db, sizeof(db), "%s/impactd.db", state);

	/* a first run, stored by impactd as the service's user */
	snprintf(exe, sizeof(exe), "%s/opt/imp/sbin/impactd", dest);
	snprintf(ctl, sizeof(ctl), "%s/opt/imp/bin/impactctl", dest);
	snprintf(fix, sizeof(fix), "%s/wheel_2acc_51k2.flac", GEN_DIR);
	snprintf(conf, sizeof(conf), "%s/wheel_2acc_51k2.conf", FIXTURE_DIR);
	{
		char *argv[] = { exe, "--replay", fix, "--config", conf, "--db", db, "--wheel", "W-1", "--quiet", NULL };

		if (as_user(uid, gid, "", NULL, err, argv) != 0)
			fail_msg("impactd as the service's user: %s", h_slurp(err));
	}
	assert_mode(state, 0750, uid, gid);
	assert_mode(db, 0640, uid, gid);
	snprintf(path, sizeof(path), "%s-shm", db);
	assert_mode(path, 0640, uid, gid);
	snprintf(path, sizeof(path), "%s-wal", db);
	assert_mode(path, 0640, uid, gid);

	/* a paced replay writes the second; the technician reads all the while */
	{
		char gl[32], uri[1200], wout[1100], werr[1100];
		char *argv[] = { exe, "--replay", fix, "--config", conf, "--db", db, "--wheel", "W-2", "--realtime",
				 "--quiet", NULL };
		char *runs[] = { ctl, "--db", db, "runs", "--csv", NULL };
		/* as the README says: a reader waits out the daemon's checkpoint at the end of a run */
		char *count[] = { "/usr/bin/sqlite3", "-cmd", ".timeout 5000", db, "SELECT count(*) FROM runs", NULL };
		char *count_ro[] = { "/usr/bin/sqlite3", "-cmd", ".timeout 5000", uri, "SELECT count(*) FROM runs",
				     NULL };
		char *cmd[16];

		snprintf(gl, sizeof(gl), "%ld", gid);
		snprintf(uri, sizeof(uri), "file:%s?mode=ro", db);
		snprintf(wout, sizeof(wout), "%s/writer.out", tmp);
		snprintf(werr, sizeof(werr), "%s/writer.err", tmp);
		if ((pid = fork()) == 0) {
			_exit(as_user(uid, gid, "", wout, werr, argv));
		}
		for (;;) {
			int done = waitpid(pid, &status, WNOHANG) == pid;
			long n;

			memcpy(cmd, runs, sizeof(runs));
			if (as_user(tech, tech, gl, out, err, cmd) != 0)
				fail_msg("impactctl runs as a member of the group: %s", h_slurp(err));
			text = h_slurp(out);
			if (!strstr(text, ",W-1,"))
				fail_msg("impactctl runs as a member of the group: %s", text);
			free(text);
			for (int k = 0; k < 2; k++) {
				if (as_user(tech, tech, gl, out, err, k ? count_ro : count) != 0)
					fail_msg("sqlite3 as a member of the group: %s", h_slurp(err));
				text = h_slurp(out);
				n = strtol(text, NULL, 10);
				free(text);
				assert_true(n == 1 || n == 2);
			}
			reads++;
			if (done)
				break;
			usleep(200000);
		}
		if (!WIFEXITED(status) || WEXITSTATUS(status) != 0)
			fail_msg("the paced replay: %s", h_slurp(werr));
		assert_true(reads >= 10);	/* 13 s of replay, read about every 0.3 s */
		assert_int_equal(as_user(tech, tech, gl, out, err, count), 0);
		text = h_slurp(out);
		assert_string_equal(text, "2\n");
		free(text);
		/* outside the group: not even the directory */
		assert_int_not_equal(as_user(other, other, "", out, err, count), 0);
		assert_int_not_equal(as_user(other, other, "", out, err, runs), 0);
	}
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
		cmocka_unit_test(test_service_readers),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
