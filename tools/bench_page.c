/*
 * bench_page.c - the page's requests, for make bench (see bench_page.h).
 *
 * Two threads: one reads /api/events and fetches /api/hit?index=N for
 * every hit event, as app.js does; one reads /api/level/events. Both read
 * with a short poll so that stop ends them at once.
 */
#include "bench_page.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

static int port;
static atomic_int quit;
static pthread_t events_thread, level_thread;
static struct bench_page_counts counts;	/* each thread its own members */

static int connect_get(const char *path)
{
	struct sockaddr_in sa = { .sin_family = AF_INET, .sin_port = htons((uint16_t)port) };
	char req[256];
	int fd = socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
	int n = snprintf(req, sizeof(req), "GET %s HTTP/1.1\r\nHost: x\r\nConnection: close\r\n\r\n",
			 path);

	inet_pton(AF_INET, "127.0.0.1", &sa.sin_addr);
	if (fd < 0 || connect(fd, (struct sockaddr *)&sa, sizeof(sa)) != 0 ||
	    write(fd, req, (size_t)n) != n) {
		if (fd >= 0)
			close(fd);
		return -1;
	}
	return fd;
}

/* GET path to its end; the bytes read, or -1. */
static long get_all(const char *path)
{
	char buf[65536];
	long total = 0;
	ssize_t r;
	int fd = connect_get(path);

	if (fd < 0)
		return -1;
	while ((r = read(fd, buf, sizeof(buf))) > 0)
		total += r;
	close(fd);
	return total;
}

/* Read a stream, calling fn on each whole "data: " line; until quit. */
static void follow(const char *path, void (*fn)(const char *line))
{
	size_t cap = 1 << 20, n = 0;
	char *buf = malloc(cap + 1);
	int fd = connect_get(path);

	while (buf && fd >= 0 && !atomic_load(&quit)) {
		struct pollfd p = { .fd = fd, .events = POLLIN };
		ssize_t r;
		char *line, *end;

		if (poll(&p, 1, 200) != 1)
			continue;
		if ((r = read(fd, buf + n, cap - n)) <= 0)
			break;
		n += (size_t)r;
		buf[n] = '\0';
		for (line = buf; (line = strstr(line, "data: ")) && (end = strstr(line, "\n\n")); line = end) {
			*end = '\0';
			fn(line + 6);
			*end = '\n';
		}
		if (line == NULL)
			line = buf + n;
		memmove(buf, line, (size_t)(buf + n - line));	/* keep a line not yet whole */
		n = (size_t)(buf + n - line);
		if (n == cap)
			n = 0;
	}
	if (fd >= 0)
		close(fd);
	free(buf);
}

static void on_event(const char *line)
{
	const char *at = strstr(line, "\"event\":\"hit\",\"index\":");
	char path[64];
	long got;

	counts.events++;
	if (at == NULL)
		return;
	counts.hits++;
	snprintf(path, sizeof(path), "/api/hit?index=%d", atoi(at + 22));
	if ((got = get_all(path)) > 0) {
		counts.views++;
		counts.view_bytes += got;
	}
}

static void on_level(const char *line)
{
	if (strstr(line, "\"ok\":true"))
		counts.levels++;
}

static void *events_main(void *arg)
{
	(void)arg;
	follow("/api/events", on_event);
	return NULL;
}

static void *level_main(void *arg)
{
	(void)arg;
	follow("/api/level/events", on_level);
	return NULL;
}

int bench_page_start(const char *sock)
{
	char path[700], url[256];
	FILE *f;

	snprintf(path, sizeof(path), "%s.web", sock);
	for (int i = 0; i < 100 && (f = fopen(path, "r")) == NULL; i++)
		usleep(50000);
	if (f == NULL || fgets(url, sizeof(url), f) == NULL || strrchr(url, ':') == NULL) {
		if (f)
			fclose(f);
		return -1;
	}
	fclose(f);
	port = atoi(strrchr(url, ':') + 1);
	memset(&counts, 0, sizeof(counts));
	atomic_store(&quit, 0);
	if (pthread_create(&events_thread, NULL, events_main, NULL) != 0)
		return -1;
	if (pthread_create(&level_thread, NULL, level_main, NULL) != 0) {
		atomic_store(&quit, 1);
		pthread_join(events_thread, NULL);
		return -1;
	}
	return 0;
}

void bench_page_stop(struct bench_page_counts *out)
{
	atomic_store(&quit, 1);
	pthread_join(events_thread, NULL);
	pthread_join(level_thread, NULL);
	*out = counts;
}
