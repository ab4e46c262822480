/*
 * bench_page.h - a client that asks of the daemon what the live page asks:
 * the event stream, the level stream, and each hit's view as its event
 * arrives. make bench runs the live session with it connected, to show
 * that a page costs the acquisition nothing.
 */
#ifndef IMPACTD_BENCH_PAGE_H
#define IMPACTD_BENCH_PAGE_H

struct bench_page_counts {
	long events, hits, views, levels;	/* events; of them hits; views read; level snapshots */
	long view_bytes;
};

/* Connect to the page's server of the daemon at socket sock (its SOCKET.web). 0 or -1. */
int bench_page_start(const char *sock);
/* Disconnect, and what it received. */
void bench_page_stop(struct bench_page_counts *out);

#endif
