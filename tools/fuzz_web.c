/*
 * fuzz_web.c - libFuzzer over the daemon's HTTP request path (make fuzz-web).
 *
 * The server of web.h runs in this process, on a free loopback port, with
 * a handler that answers every request as the daemon's would have to (a
 * JSON object); each input is sent as the bytes of one connection, its
 * write side then shut, and the answer read until the server closes (or,
 * for the event stream, which stays open by design, until its headers).
 * What must hold: no crash, no sanitizer report, an answer or a close
 * within 10 s (a closed event stream frees its slot within 0.1 s), and the
 * server still taking a good request after. (A wait interrupted by
 * libFuzzer's own timeout alarm is resumed: it is not the server's.)
 */
#include "webhttp.h"

#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

int LLVMFuzzerInitialize(int *argc, char ***argv);
int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static struct web *w;
static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static int port;

static void answer(void *arg, const struct ctl_request *req, FILE *reply)
{
	(void)arg;
	fprintf(reply, "{\"v\":1,\"ok\":true,\"cmd\":\"%s\",\"index\":%d}", ctl_cmd_name(req->cmd),
		req->index);
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
	static const char token[] = "0123456789abcdef0123456789abcdef";
	struct web_params p = { .listen = "127.0.0.1:0", .www = "", .token = token, .fn = answer,
				.lock = &lock };

	(void)argc, (void)argv;
	signal(SIGPIPE, SIG_IGN);
	if (webhttp_ops.open(&w, &p) < 0)	/* the server itself, linked in: no part to load */
		abort();
	port = webhttp_ops.get_port(w);
	return 0;
}

/*
 * Send data [size] on a fresh connection, shut the write side, read until
 * closed; the answer's first bytes into head [4096].
 */
static void exchange(const uint8_t *data, size_t size, char *head)
{
	struct sockaddr_in sa = { .sin_family = AF_INET, .sin_port = htons((uint16_t)port) };
	int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
	char buf[4096];
	size_t got = 0;

	head[0] = '\0';

	inet_pton(AF_INET, "127.0.0.1", &sa.sin_addr);
	if (fd < 0 || connect(fd, (struct sockaddr *)&sa, sizeof(sa)) != 0)
		abort();	/* the server stopped accepting */
	for (size_t off = 0; off < size;) {
		ssize_t n = write(fd, data + off, size - off);

		if (n <= 0)
			break;	/* the server closed it early: fine */
		off += (size_t)n;
	}
	shutdown(fd, SHUT_WR);
	for (;;) {
		struct pollfd pf = { .fd = fd, .events = POLLIN };
		ssize_t n;
		int rc;

		while ((rc = poll(&pf, 1, 10000)) < 0 && errno == EINTR)
			;	/* libFuzzer's timeout alarm, not the server */
		if (rc != 1)
			abort();	/* neither an answer nor a close in 10 s */
		if ((n = read(fd, buf, sizeof(buf))) <= 0)
			break;
		if (got + (size_t)n < 4096) {
			memcpy(head + got, buf, (size_t)n);
			got += (size_t)n;
			head[got] = '\0';
			if (strstr(head, "text/event-stream"))	/* a stream stays open: by design */
				break;
		}
	}
	close(fd);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
	static const char good[] = "GET /api/status HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n";

	char head[4096];

	exchange(data, size, head);
	exchange((const uint8_t *)good, sizeof(good) - 1, head);	/* and the server still answers */
	if (strncmp(head, "HTTP/1.1 200 ", 13) != 0)
		abort();
	return 0;
}
