/*
 * test_daemon.c - impactd in daemon mode, as systemd would run it: the
 * notifications it sends to $NOTIFY_SOCKET (READY, STATUS, RELOADING,
 * STOPPING), status through impactctl --socket, requests that must not
 * hurt it, SIGHUP with a bad then a good configuration, SIGTERM; and
 * impactctl without --socket or --db, taking them from the configuration
 * $IMPACTD_CONF names.
 */
#include "harness.h"

#include <errno.h>
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <grp.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

extern char **environ;

static const char *dir;
static char sock[256], conf[256], errlog[256], notify_path[256];
static int notify_fd = -1;
static pid_t pid;

static void write_conf(const char *text)
{
	FILE *f = fopen(conf, "w");

	assert_non_null(f);
	fputs(text, f);
	fclose(f);
}

/* the next notification datagram (NUL-terminated in buf), or "" after timeout_ms */
static const char *notification(char *buf, size_t len, int timeout_ms)
{
	struct pollfd p = { .fd = notify_fd, .events = POLLIN };
	ssize_t n;

	buf[0] = '\0';
	if (poll(&p, 1, timeout_ms) <= 0)
		return buf;
	n = recv(notify_fd, buf, len - 1, 0);
	buf[n > 0 ? n : 0] = '\0';
	return buf;
}

/* run impactctl --socket sock ARGS...; stdout into out (malloc'ed) */
static int ctl(char **out, char **err, const char *a, const char *b, const char *c)
{
	char exe[512], o[512], e[512];
	char *argv[] = { exe, "--socket", sock, (char *)a, (char *)b, (char *)c, NULL };
	int rc;

	snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
	snprintf(o, sizeof(o), "%s/ctl.out", dir);
	snprintf(e, sizeof(e), "%s/ctl.err", dir);
	rc = h_run(argv, o, e);
	*out = h_slurp(o);
	*err = h_slurp(e);
	return rc;
}

static int setup(void **state)
{
	struct sockaddr_un sa = { .sun_family = AF_UNIX };
	char exe[512], env[300];
	char *argv[] = { exe, "--config", conf, "--socket", sock, NULL };

	(void)state;
	dir = h_tmpdir();
	snprintf(sock, sizeof(sock), "%s/ctl.sock", dir);
	snprintf(conf, sizeof(conf), "%s/d.conf", dir);
	snprintf(errlog, sizeof(errlog), "%s/daemon.err", dir);
	snprintf(notify_path, sizeof(notify_path), "%s/notify", dir);
	write_conf("[acquisition]\nsample_rate = 25600\n\n[channel radial]\nindex = 0\n"
		   "sensitivity_mv_g = 10\n\n[channel hammer]\nindex = 1\nsensitivity_mv_n = 2.25\n");
	notify_fd = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
	memcpy(sa.sun_path, notify_path, strlen(notify_path) + 1);
	if (bind(notify_fd, (struct sockaddr *)&sa, sizeof(sa)) < 0)
		return -1;

	snprintf(env, sizeof(env), "NOTIFY_SOCKET=%s", notify_path);
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	pid = h_spawn(argv, NULL, errlog, env);
	return 0;
}

static int teardown(void **state)
{
	(void)state;
	h_kill(pid);
	close(notify_fd);
	h_rmdir(dir);
	return 0;
}

static void test_daemon_lifecycle(void **state)
{
	char buf[4096], *out, *err;
	struct stat st;
	int status;

	(void)state;
	/* READY only once the socket exists */
	assert_non_null(strstr(notification(buf, sizeof(buf), 10000), "READY=1"));
	assert_non_null(strstr(buf, "STATUS=idle"));
	assert_int_equal(stat(sock, &st), 0);
	assert_int_equal(st.st_mode & 0777, 0660);

	/* status: the configuration it was given */
	assert_int_equal(ctl(&out, &err, "status", "--json", NULL), 0);
	assert_non_null(strstr(out, "\"state\":\"idle\""));
	assert_non_null(strstr(out, "\"sample_rate\":25600"));
	assert_non_null(strstr(out, "\"channels\":[\"radial\",\"hammer\"]"));
	free(out), free(err);

	/* a session needs a source: replay without a file cannot start, and says so;
	 * stop without a session is refused; usage errors stay in impactctl */
	assert_int_equal(ctl(&out, &err, "start", "--wheel", "W-1"), 1);
	assert_non_null(strstr(err, "cannot start the acquisition: driver 'replay': no file to replay"));
	assert_null(strstr(err, "see the daemon's log"));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, "stop", NULL, NULL), 1);
	assert_non_null(strstr(err, "no session is running"));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, "accept-last", NULL, NULL), 1);
	assert_non_null(strstr(err, "no session is running"));
	free(out), free(err);
	assert_int_equal(ctl(&out, &err, "start", NULL, NULL), 2);
	assert_non_null(strstr(err, "start needs --wheel ID"));
	free(out), free(err);

	/* text that would forge a log line or break a reply is refused where it comes in */
	{
		static const struct { const char *req, *why; } bad[] = {
			{ "{\"v\":1,\"cmd\":\"start\",\"wheel\":\"W\\nsession stored as run 9\"}",
			  "wheel: holds a control character" },
			{ "{\"v\":1,\"cmd\":\"start\",\"wheel\":\"\xff\xfe\"}", "wheel: is not valid UTF-8" },
			{ "{\"v\":1,\"cmd\":\"start\",\"wheel\":\"W\",\"operator\":\"a\\u001bb\"}",
			  "operator: holds a control character" },
			{ "{\"v\":1,\"cmd\":\"start\",\"wheel\":\"WWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWW"
			  "WWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWWW\"}",
			  "wheel: longer than 127 bytes" },
		};

		for (size_t i = 0; i < sizeof(bad) / sizeof(bad[0]); i++) {
			char req[512], line[512];
			int fd;

			snprintf(req, sizeof(req), "%s\n", bad[i].req);
			fd = h_ctl_connect(sock, req);
			h_next_line(fd, line, sizeof(line), 5000);
			close(fd);
			if (strstr(line, "\"ok\":false") == NULL || strstr(line, bad[i].why) == NULL)
				fail_msg("%s: the reply '%s' lacks '%s'", bad[i].req, line, bad[i].why);
		}
	}
	assert_int_equal(ctl(&out, &err, "frob", NULL, NULL), 1);
	assert_non_null(strstr(err, "unknown command 'frob'"));
	free(out), free(err);

	/* garbage and an oversized line do not hurt it */
	{
		struct sockaddr_un sa = { .sun_family = AF_UNIX };
		static char big[20000];
		int fd = socket(AF_UNIX, SOCK_STREAM, 0);

		memcpy(sa.sun_path, sock, strlen(sock) + 1);
		assert_int_equal(connect(fd, (struct sockaddr *)&sa, sizeof(sa)), 0);
		memset(big, '{', sizeof(big));
		big[sizeof(big) - 1] = '\n';
		assert_int_equal(send(fd, big, sizeof(big), MSG_NOSIGNAL), (ssize_t)sizeof(big));
		assert_int_equal(send(fd, "\x01\xff\n", 3, MSG_NOSIGNAL), 3);
		close(fd);
	}
	assert_int_equal(ctl(&out, &err, "status", NULL, NULL), 0);
	assert_string_equal(out, "idle\n");		/* for people, without --json */
	free(out), free(err);

	/* SIGHUP with a bad file: the running configuration stays */
	write_conf("[acquisition]\nsample_rate = 51200\n\n[trigger]\nlevel = -3\n");
	assert_int_equal(kill(pid, SIGHUP), 0);
	assert_non_null(strstr(notification(buf, sizeof(buf), 5000), "RELOADING=1"));
	assert_non_null(strstr(notification(buf, sizeof(buf), 5000), "READY=1"));
	assert_non_null(strstr(buf, "reload failed"));
	assert_int_equal(ctl(&out, &err, "status", "--json", NULL), 0);
	assert_non_null(strstr(out, "\"sample_rate\":25600"));
	free(out), free(err);
	out = h_slurp(errlog);
	assert_non_null(strstr(out, "d.conf:5: [trigger] level: -3 is out of range"));
	assert_non_null(strstr(out, "d.conf: not reloaded; keeping the running configuration"));
	free(out);

	/* SIGHUP with a good one: it takes it */
	write_conf("[acquisition]\nsample_rate = 51200\n");
	assert_int_equal(kill(pid, SIGHUP), 0);
	assert_non_null(strstr(notification(buf, sizeof(buf), 5000), "RELOADING=1"));
	assert_non_null(strstr(notification(buf, sizeof(buf), 5000), "READY=1"));
	assert_null(strstr(buf, "reload failed"));
	assert_int_equal(ctl(&out, &err, "status", "--json", NULL), 0);
	assert_non_null(strstr(out, "\"sample_rate\":51200"));
	assert_non_null(strstr(out, "\"channels\":[\"radial\",\"axial\"]"));
	free(out), free(err);

	/* someone outside the socket's group is told so, not that the daemon is not running */
	if (geteuid() == 0) {
		char exe[512], errpath[700], *text;
		int cst, fd;
		pid_t c;

		snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
		snprintf(errpath, sizeof(errpath), "%s/nobody.err", dir);
		assert_true((fd = open(errpath, O_WRONLY | O_CREAT | O_TRUNC, 0644)) >= 0);
		if ((c = fork()) == 0) {
			dup2(fd, 2);
			if (setgroups(0, NULL) != 0 || setgid(65534) != 0 || setuid(65534) != 0)
				_exit(126);
			execl(exe, exe, "--socket", sock, "status", (char *)NULL);
			_exit(127);
		}
		close(fd);
		assert_int_equal(waitpid(c, &cst, 0), c);
		assert_true(WIFEXITED(cst));
		assert_int_equal(WEXITSTATUS(cst), 1);
		text = h_slurp(errpath);
		if (!strstr(text, ": permission denied: the socket belongs to impactd's group"))
			fail_msg("as nobody: %s", text);
		free(text);
	}

	/* SIGTERM: STOPPING, exit 0, the socket removed */
	assert_int_equal(kill(pid, SIGTERM), 0);
	assert_non_null(strstr(notification(buf, sizeof(buf), 5000), "STOPPING=1"));
	assert_int_equal(waitpid(pid, &status, 0), pid);
	pid = 0;
	assert_true(WIFEXITED(status));
	assert_int_equal(WEXITSTATUS(status), 0);
	assert_false(h_exists(sock));
	assert_int_equal(ctl(&out, &err, "status", NULL, NULL), 1);	/* nobody there */
	assert_non_null(strstr(err, "no daemon listens there (is impactd running"));
	free(out), free(err);
}

/* a bad configuration at start is exit status 2, and no socket is left */
static void test_daemon_bad_start(void **state)
{
	char exe[512], bad[300], e[300], s[300], *text;
	char *argv[] = { exe, "--config", bad, "--socket", s, NULL };
	FILE *f;

	(void)state;
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(bad, sizeof(bad), "%s/bad.conf", dir);
	snprintf(e, sizeof(e), "%s/bad.err", dir);
	snprintf(s, sizeof(s), "%s/bad.sock", dir);
	f = fopen(bad, "w");
	fputs("[daemon]\nstore_on_term = maybe\n", f);
	fclose(f);
	assert_int_equal(h_run(argv, NULL, e), 2);
	text = h_slurp(e);
	assert_non_null(strstr(text, "bad.conf:2: [daemon] store_on_term: 'maybe' is not on or off"));
	free(text);
	assert_false(h_exists(s));
	/* a socket path in a missing directory: exit status 1, the path named */
	snprintf(s, sizeof(s), "%s/missing/x.sock", dir);
	f = fopen(bad, "w");
	fclose(f);
	assert_int_equal(h_run(argv, NULL, e), 1);
	text = h_slurp(e);
	assert_non_null(strstr(text, s));
	free(text);
}

/* impactctl ARGS... with IMPACTD_CONF=env (NULL: unset); stdout, stderr into *out, *err */
static int ctl_env(const char *env, char **out, char **err, const char *a, const char *b)
{
	char exe[512], o[512], e[512];
	char *argv[] = { exe, (char *)a, (char *)b, NULL };
	int rc;

	if (env)
		setenv("IMPACTD_CONF", env, 1);
	else
		unsetenv("IMPACTD_CONF");
	snprintf(exe, sizeof(exe), "%s/impactctl", BUILD_DIR);
	snprintf(o, sizeof(o), "%s/ctl.out", dir);
	snprintf(e, sizeof(e), "%s/ctl.err", dir);
	rc = h_run(argv, o, e);
	unsetenv("IMPACTD_CONF");
	*out = h_slurp(o);
	*err = h_slurp(e);
	return rc;
}

/* Without --socket or --db, impactctl reads them from $IMPACTD_CONF (or the system's file). */
static void test_defaults_from_configuration(void **state)
{
	char exe[512], c2[300], s2[300], db2[300], e2[300], *out, *err;
	char *argv[] = { exe, "--config", c2, NULL };
	struct h_fix fx;
	FILE *f;
	int p2;

	(void)state;
	snprintf(exe, sizeof(exe), "%s/impactd", BUILD_DIR);
	snprintf(c2, sizeof(c2), "%s/system.conf", dir);
	snprintf(s2, sizeof(s2), "%s/system.sock", dir);
	snprintf(db2, sizeof(db2), "%s/system.db", dir);
	snprintf(e2, sizeof(e2), "%s/system.err", dir);
	h_fix_load(&fx, "wheel_2acc_51k2");
	assert_int_equal(h_replay("wheel_2acc_51k2", fx.output, db2, "W-SYS"), 0);
	f = fopen(c2, "w");
	fprintf(f, "[acquisition]\nsample_rate = 51200\n\n[channel radial]\nindex = 0\n"
		"sensitivity_mv_g = 10\n\n[store]\ndb = %s\n\n[daemon]\nsocket = %s\n", db2, s2);
	fclose(f);
	p2 = h_spawn(argv, NULL, e2, NULL);
	for (int i = 0; i < 500 && !h_exists(s2); i++)
		usleep(10000);

	assert_int_equal(ctl_env(c2, &out, &err, "status", NULL), 0);
	assert_string_equal(out, "idle\n");
	free(out), free(err);
	assert_int_equal(ctl_env(c2, &out, &err, "runs", "--csv"), 0);
	if (!strstr(out, ",W-SYS,"))
		fail_msg("impactctl runs, the database from IMPACTD_CONF: %s%s", out, err);
	free(out), free(err);
	h_kill(p2);

	/* no daemon there: the message says where the path came from */
	assert_int_equal(ctl_env(c2, &out, &err, "status", NULL), 1);
	if (!strstr(err, s2) || !strstr(err, "[daemon] socket of ") || !strstr(err, c2))
		fail_msg("impactctl status, no daemon: %s", err);
	free(out), free(err);
	/* a configuration named that cannot be read: usage error, the file named */
	assert_int_equal(ctl_env("/nonexistent/impactd.conf", &out, &err, "runs", NULL), 2);
	assert_non_null(strstr(err, "IMPACTD_CONF=/nonexistent/impactd.conf: No such file or directory"));
	free(out), free(err);
	/* one with an error: named with its line, and no defaults taken from it */
	f = fopen(c2, "w");
	fputs("[store]\nkeep_records = maybe\n", f);
	fclose(f);
	assert_int_equal(ctl_env(c2, &out, &err, "runs", NULL), 2);
	assert_non_null(strstr(err, "system.conf:2: [store] keep_records"));
	free(out), free(err);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test(test_daemon_lifecycle),
		cmocka_unit_test(test_daemon_bad_start),
		cmocka_unit_test(test_defaults_from_configuration),
	};

	return cmocka_run_group_tests(tests, setup, teardown);
}
