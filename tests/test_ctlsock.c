/*
 * test_ctlsock.c - the control socket, with real clients on a real UNIX
 * socket: replies line by line, pipelined and byte-split requests,
 * malformed, oversized and NUL-laden lines, clients that vanish mid-line,
 * the client limit, watchers, the socket file's mode and group, stale and
 * live sockets, and (as root) a client of another uid refused.
 */
#include "harness.h"

#include "ctlsock.h"

#include <errno.h>
#include <grp.h>
#include <poll.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

static int handled_total;

static void handler(void *arg, struct ctlsock *s, int client, const struct ctl_request *req, FILE *reply)
{
	(void)arg;
	handled_total++;
	if (req->cmd == CTL_WATCH)
		ctlsock_set_watch(s, client, true);
	if (req->cmd == CTL_ABORT)
		return;		/* a handler may send nothing */
	fprintf(reply, "{\"v\":1,\"ok\":true,\"cmd\":\"%s\",\"wheel\":\"%s\",\"averages\":%d}",
		ctl_cmd_name(req->cmd), req->wheel, req->averages);
}

static int cli_connect(const char *path)
{
	struct sockaddr_un sa = { .sun_family = AF_UNIX };
	int fd = socket(AF_UNIX, SOCK_STREAM, 0);

	assert_true(fd >= 0);
	snprintf(sa.sun_path, sizeof(sa.sun_path), "%s", path);
	if (connect(fd, (struct sockaddr *)&sa, sizeof(sa)) < 0) {
		int e = errno;

		close(fd);
		return -e;
	}
	return fd;
}

static void cli_send(int fd, const char *buf, size_t n)
{
	assert_int_equal(send(fd, buf, n, MSG_NOSIGNAL), (ssize_t)n);
}

static void cli_puts(int fd, const char *text)
{
	cli_send(fd, text, strlen(text));
}

/* read and discard whatever has arrived */
static void cli_drain(int fd)
{
	char buf[65536];

	while (recv(fd, buf, sizeof(buf), MSG_DONTWAIT) > 0)
		;
}

/* let the server run until it has nothing more to do */
static void pump(struct ctlsock *s)
{
	for (int i = 0; i < 5; i++)
		assert_true(ctlsock_poll(s, 20) >= 0);
}

/* one reply line (newline stripped) into buf; "" when none arrives, "EOF" at end */
static const char *cli_line(int fd, char *buf, size_t len)
{
	size_t n = 0;

	while (n + 1 < len) {
		struct pollfd p = { .fd = fd, .events = POLLIN };
		ssize_t r;

		if (poll(&p, 1, 200) <= 0)
			break;
		r = recv(fd, buf + n, 1, 0);
		if (r <= 0) {
			if (n == 0)
				snprintf(buf, len, "EOF");
			return buf;
		}
		if (buf[n] == '\n')
			break;
		n++;
	}
	buf[n] = '\0';
	return buf;
}

struct fx {
	const char *dir;
	char path[512];
	struct ctlsock *s;
};

static int setup(void **state)
{
	static struct fx f;

	f.dir = h_tmpdir();
	snprintf(f.path, sizeof(f.path), "%s/ctl.sock", f.dir);
	if (ctlsock_open(&f.s, f.path, NULL, handler, NULL) < 0)
		return -1;
	*state = &f;
	return 0;
}

static int teardown(void **state)
{
	struct fx *f = *state;

	ctlsock_close(f->s);
	assert_false(h_exists(f->path));	/* close removes the socket file */
	h_rmdir(f->dir);
	return 0;
}

static void test_requests(void **state)
{
	struct fx *f = *state;
	char line[CTLSOCK_MAX_REPLY];
	const char *req = "{\"v\":1,\"cmd\":\"start\",\"wheel\":\"W-17\",\"averages\":5}\n";
	int fd = cli_connect(f->path);
	struct stat st;

	assert_true(fd >= 0);
	assert_int_equal(stat(f->path, &st), 0);
	assert_true(S_ISSOCK(st.st_mode));
	assert_int_equal(st.st_mode & 0777, 0660);

	cli_puts(fd, "{\"v\":1,\"cmd\":\"status\"}\n");
	pump(f->s);
	assert_string_equal(cli_line(fd, line, sizeof(line)),
			    "{\"v\":1,\"ok\":true,\"cmd\":\"status\",\"wheel\":\"\",\"averages\":0}");
	/* two requests in one write, CRLF on the second */
	cli_puts(fd, "{\"v\":1,\"cmd\":\"stop\"}\n{\"v\":1,\"cmd\":\"accept-last\"}\r\n");
	pump(f->s);
	assert_non_null(strstr(cli_line(fd, line, sizeof(line)), "\"cmd\":\"stop\""));
	assert_non_null(strstr(cli_line(fd, line, sizeof(line)), "\"cmd\":\"accept-last\""));
	/* one request a byte at a time, the server polled in between */
	for (const char *p = req; *p; p++) {
		cli_send(fd, p, 1);
		assert_true(ctlsock_poll(f->s, 0) >= 0);
		if (p[1])
			assert_string_equal(cli_line(fd, line, sizeof(line)), "");	/* no early reply */
	}
	pump(f->s);
	assert_string_equal(cli_line(fd, line, sizeof(line)),
			    "{\"v\":1,\"ok\":true,\"cmd\":\"start\",\"wheel\":\"W-17\",\"averages\":5}");
	/* a handler that writes nothing sends nothing */
	cli_puts(fd, "{\"v\":1,\"cmd\":\"abort\"}\n");
	pump(f->s);
	assert_string_equal(cli_line(fd, line, sizeof(line)), "");
	close(fd);
	pump(f->s);
	assert_int_equal(ctlsock_get_clients(f->s), 0);
}

static void test_bad_requests(void **state)
{
	struct fx *f = *state;
	char line[CTLSOCK_MAX_REPLY];
	static char big[3 * CTL_MAX_LINE];
	int fd = cli_connect(f->path), before = handled_total;

	assert_true(fd >= 0);
	cli_puts(fd, "not json\n");
	pump(f->s);
	assert_string_equal(cli_line(fd, line, sizeof(line)),
			    "{\"v\":1,\"ok\":false,\"error\":\"at byte 0: a request is a JSON object\"}");
	/* the error quotes the request's own text, escaped */
	cli_puts(fd, "{\"v\":1,\"cmd\":\"x\\\"y\"}\n");
	pump(f->s);
	assert_string_equal(cli_line(fd, line, sizeof(line)),
			    "{\"v\":1,\"ok\":false,\"error\":\"unknown command 'x\\\"y'\"}");
	/* NUL bytes inside a line */
	cli_send(fd, "{\"v\":1,\0\"cmd\":\"status\"}\n", 24);
	pump(f->s);
	assert_non_null(strstr(cli_line(fd, line, sizeof(line)), "\"ok\":false,\"error\":\"at byte 7: expected a string"));
	/* an empty line */
	cli_puts(fd, "\n");
	pump(f->s);
	assert_non_null(strstr(cli_line(fd, line, sizeof(line)), "\"ok\":false"));
	/* oversized: three times the limit, then a newline: one error, then service as usual */
	memset(big, ' ', sizeof(big));
	cli_send(fd, big, sizeof(big));
	pump(f->s);
	cli_puts(fd, "\n{\"v\":1,\"cmd\":\"status\"}\n");
	pump(f->s);
	assert_string_equal(cli_line(fd, line, sizeof(line)),
			    "{\"v\":1,\"ok\":false,\"error\":\"a request longer than 4096 bytes\"}");
	assert_non_null(strstr(cli_line(fd, line, sizeof(line)), "\"ok\":true,\"cmd\":\"status\""));
	assert_string_equal(cli_line(fd, line, sizeof(line)), "");	/* and nothing more */
	assert_int_equal(handled_total, before + 1);	/* only the valid one reached the handler */
	/* a client that leaves mid-line: no reply owed, the server carries on */
	cli_puts(fd, "{\"v\":1,\"cmd\":\"sta");
	close(fd);
	pump(f->s);
	assert_int_equal(ctlsock_get_clients(f->s), 0);
	fd = cli_connect(f->path);
	cli_puts(fd, "{\"v\":1,\"cmd\":\"status\"}\n");
	pump(f->s);
	assert_non_null(strstr(cli_line(fd, line, sizeof(line)), "\"ok\":true"));
	close(fd);
}

/*
 * Sixteen clients that trickle bytes and never end a line (an attack, or
 * a stuck tool) do not lock an operator out: once they have owed a line
 * for the grace, a new connection takes the slot of the most overdue, and
 * gets its answer; a watcher keeps its slot all along.
 */
static void test_slow_clients_do_not_lock_out(void **state)
{
	struct fx *f = *state;
	char line[CTLSOCK_MAX_REPLY];
	int fds[CTLSOCK_MAX_CLIENTS], op, dropped = 0;
	struct timespec grace = { CTLSOCK_GRACE_MS / 1000, (CTLSOCK_GRACE_MS % 1000) * 1000000L + 200000000L };

	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++) {
		assert_true((fds[i] = cli_connect(f->path)) >= 0);
		pump(f->s);
	}
	cli_puts(fds[0], "{\"v\":1,\"cmd\":\"watch\"}\n");	/* client 0 watches */
	pump(f->s);
	cli_line(fds[0], line, sizeof(line));
	for (int i = 1; i < CTLSOCK_MAX_CLIENTS; i++)
		cli_puts(fds[i], "{\"v\":1,");		/* the rest trickle */
	pump(f->s);
	assert_int_equal(ctlsock_get_clients(f->s), CTLSOCK_MAX_CLIENTS);
	nanosleep(&grace, NULL);
	assert_true((op = cli_connect(f->path)) >= 0);
	cli_puts(op, "{\"v\":1,\"cmd\":\"status\"}\n");
	pump(f->s);
	assert_non_null(strstr(cli_line(op, line, sizeof(line)), "\"ok\":true,\"cmd\":\"status\""));
	assert_int_equal(ctlsock_get_clients(f->s), CTLSOCK_MAX_CLIENTS);
	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++)
		dropped += strcmp(cli_line(fds[i], line, sizeof(line)), "EOF") == 0;
	assert_int_equal(dropped, 1);	/* one trickler gave its slot */
	assert_int_equal(ctlsock_broadcast(f->s, "{\"hit\":1}"), 1);	/* the watcher kept its */
	assert_string_equal(cli_line(fds[0], line, sizeof(line)), "{\"hit\":1}");
	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++)
		close(fds[i]);
	close(op);
	pump(f->s);
	assert_int_equal(ctlsock_get_clients(f->s), 0);
}

static void test_clients_and_watchers(void **state)
{
	struct fx *f = *state;
	char line[CTLSOCK_MAX_REPLY];
	int fds[CTLSOCK_MAX_CLIENTS + 1];

	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++) {
		fds[i] = cli_connect(f->path);
		assert_true(fds[i] >= 0);
	}
	pump(f->s);
	assert_int_equal(ctlsock_get_clients(f->s), CTLSOCK_MAX_CLIENTS);
	/* one more is told so and closed */
	fds[CTLSOCK_MAX_CLIENTS] = cli_connect(f->path);
	pump(f->s);
	assert_string_equal(cli_line(fds[CTLSOCK_MAX_CLIENTS], line, sizeof(line)),
			    "{\"v\":1,\"ok\":false,\"error\":\"too many clients\"}");
	assert_string_equal(cli_line(fds[CTLSOCK_MAX_CLIENTS], line, sizeof(line)), "EOF");
	close(fds[CTLSOCK_MAX_CLIENTS]);
	/* clients 1 and 3 watch; a broadcast reaches them only */
	cli_puts(fds[1], "{\"v\":1,\"cmd\":\"watch\"}\n");
	cli_puts(fds[3], "{\"v\":1,\"cmd\":\"watch\"}\n");
	pump(f->s);
	cli_line(fds[1], line, sizeof(line));
	cli_line(fds[3], line, sizeof(line));
	assert_int_equal(ctlsock_broadcast(f->s, "{\"hit\":1}"), 2);
	assert_string_equal(cli_line(fds[1], line, sizeof(line)), "{\"hit\":1}");
	assert_string_equal(cli_line(fds[3], line, sizeof(line)), "{\"hit\":1}");
	assert_string_equal(cli_line(fds[0], line, sizeof(line)), "");
	/* one client only, and not a free slot */
	assert_int_equal(ctlsock_send(f->s, 0, "{\"to\":0}"), 0);
	assert_string_equal(cli_line(fds[0], line, sizeof(line)), "{\"to\":0}");
	assert_string_equal(cli_line(fds[2], line, sizeof(line)), "");
	assert_int_equal(ctlsock_send(f->s, CTLSOCK_MAX_CLIENTS, "{}"), -ENOTCONN);
	/* a watcher that stops reading is dropped once its socket is full, not waited
	 * for; one that keeps reading keeps its lines */
	{
		char hit[4000];
		int reached = 2, rounds = 0;

		memset(hit, 'x', sizeof(hit));
		memcpy(hit, "{\"x\":\"", 6);
		strcpy(hit + sizeof(hit) - 3, "\"}");
		while (reached == 2 && rounds++ < 100000) {
			reached = ctlsock_broadcast(f->s, hit);
			cli_drain(fds[3]);
		}
		assert_int_equal(reached, 1);
		assert_true(rounds > 2);
		assert_int_equal(ctlsock_get_clients(f->s), CTLSOCK_MAX_CLIENTS - 1);
		assert_string_equal(cli_line(fds[1], line, sizeof(line)), hit);	/* what it had */
		assert_int_equal(ctlsock_broadcast(f->s, "{\"hit\":2}"), 1);
		assert_string_equal(cli_line(fds[3], line, sizeof(line)), "{\"hit\":2}");
	}
	for (int i = 0; i < CTLSOCK_MAX_CLIENTS; i++)
		close(fds[i]);
	pump(f->s);
	assert_int_equal(ctlsock_get_clients(f->s), 0);
}

static void test_socket_file(void **state)
{
	struct fx *f = *state;
	struct ctlsock *other = NULL;
	char path[600], *text;
	FILE *fp;
	int fd;

	/* a live socket is not taken over */
	h_stderr_begin();
	assert_int_equal(ctlsock_open(&other, f->path, NULL, handler, NULL), -EADDRINUSE);
	assert_non_null(strstr(h_stderr_end(), "another daemon is listening"));
	assert_null(other);
	fd = cli_connect(f->path);	/* and the first still serves */
	assert_true(fd >= 0);
	close(fd);
	/* a stale socket (bound, never listened, closed) is replaced */
	snprintf(path, sizeof(path), "%s/stale.sock", f->dir);
	{
		struct sockaddr_un sa = { .sun_family = AF_UNIX };
		int sfd = socket(AF_UNIX, SOCK_STREAM, 0);

		assert_true(strlen(path) < sizeof(sa.sun_path));
		memcpy(sa.sun_path, path, strlen(path) + 1);
		assert_int_equal(bind(sfd, (struct sockaddr *)&sa, sizeof(sa)), 0);
		close(sfd);
	}
	assert_int_equal(ctlsock_open(&other, path, NULL, handler, NULL), 0);
	fd = cli_connect(path);
	assert_true(fd >= 0);
	close(fd);
	ctlsock_close(other);
	/* a regular file is left alone */
	snprintf(path, sizeof(path), "%s/file", f->dir);
	fp = fopen(path, "w");
	fputs("precious", fp);
	fclose(fp);
	h_stderr_begin();
	assert_int_equal(ctlsock_open(&other, path, NULL, handler, NULL), -EEXIST);
	assert_non_null(strstr(h_stderr_end(), "is not a socket"));
	text = h_slurp(path);
	assert_string_equal(text, "precious");
	free(text);
	/* unknown group, over-long path, missing directory */
	snprintf(path, sizeof(path), "%s/g.sock", f->dir);
	h_stderr_begin();
	assert_int_equal(ctlsock_open(&other, path, "no-such-group-impactd", handler, NULL), -ENOENT);
	assert_non_null(strstr(h_stderr_end(), "socket_group 'no-such-group-impactd': no such group"));
	assert_false(h_exists(path));
	{
		char lng[200];

		memset(lng, 'a', sizeof(lng) - 1);
		lng[0] = '/', lng[sizeof(lng) - 1] = '\0';
		h_stderr_begin();
		assert_int_equal(ctlsock_open(&other, lng, NULL, handler, NULL), -ENAMETOOLONG);
		h_stderr_end();
	}
	snprintf(path, sizeof(path), "%s/none/x.sock", f->dir);
	h_stderr_begin();
	assert_int_equal(ctlsock_open(&other, path, NULL, handler, NULL), -ENOENT);
	assert_non_null(strstr(h_stderr_end(), path));
	ctlsock_close(NULL);
}

/* as root: the group is applied, and a client of another uid and group is refused */
static void test_permissions(void **state)
{
	struct fx *f = *state;
	struct ctlsock *g = NULL;
	struct group *gr;
	struct stat st;
	char path[600];
	pid_t pid;
	int status;

	if (geteuid() != 0) {
		skip();
		return;
	}
	gr = getgrnam("nogroup");
	assert_non_null(gr);
	snprintf(path, sizeof(path), "%s/g.sock", f->dir);
	assert_int_equal(ctlsock_open(&g, path, "nogroup", handler, NULL), 0);
	assert_int_equal(stat(path, &st), 0);
	assert_int_equal(st.st_gid, gr->gr_gid);
	assert_int_equal(st.st_mode & 0777, 0660);
	/* the directory must let others reach the socket: only the socket's mode decides */
	assert_int_equal(chmod(f->dir, 0755), 0);
	pid = fork();
	assert_true(pid >= 0);
	if (pid == 0) {
		int fd;

		if (setgroups(0, NULL) < 0 || setgid(65534 - 1) < 0 || setuid(65534) < 0)
			_exit(10);
		fd = cli_connect(f->path);
		_exit(fd == -EACCES ? 0 : fd >= 0 ? 11 : 12);
	}
	assert_int_equal(waitpid(pid, &status, 0), pid);
	assert_true(WIFEXITED(status));
	assert_int_equal(WEXITSTATUS(status), 0);	/* refused with EACCES */
	/* a member of the socket's group may connect */
	pid = fork();
	if (pid == 0) {
		int fd;

		if (setgroups(0, NULL) < 0 || setgid(gr->gr_gid) < 0 || setuid(65534) < 0)
			_exit(10);
		fd = cli_connect(path);
		_exit(fd >= 0 ? 0 : 12);
	}
	assert_int_equal(waitpid(pid, &status, 0), pid);
	assert_true(WIFEXITED(status));
	assert_int_equal(WEXITSTATUS(status), 0);
	ctlsock_close(g);
}

int main(void)
{
	const struct CMUnitTest tests[] = {
		cmocka_unit_test_setup_teardown(test_requests, setup, teardown),
		cmocka_unit_test_setup_teardown(test_bad_requests, setup, teardown),
		cmocka_unit_test_setup_teardown(test_clients_and_watchers, setup, teardown),
		cmocka_unit_test_setup_teardown(test_slow_clients_do_not_lock_out, setup, teardown),
		cmocka_unit_test_setup_teardown(test_socket_file, setup, teardown),
		cmocka_unit_test_setup_teardown(test_permissions, setup, teardown),
	};

	return cmocka_run_group_tests(tests, NULL, NULL);
}
