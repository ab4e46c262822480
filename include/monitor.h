/*
 * monitor.h - the idle level: the configured device read while no session
 * runs, so the technician can set the trigger against a live level.
 *
 * A monitor opens the driver (paced, as a session would), reads it on a
 * thread of its own and pushes every frame into a level (level.h); a
 * recording that ends is opened again from its start, a lost device is
 * waited for as the driver reconnects. It detects, judges and stores
 * nothing, and holds the device only between monitor_start and
 * monitor_stop: the daemon stops it before a session opens the device.
 *
 * Invariant: a snapshot is of frames read since monitor_start, in order.
 * Threads: monitor_start, monitor_stop and monitor_get_level from one
 * thread (the daemon's loop); the reading thread is the monitor's own.
 */
#ifndef IMPACTD_MONITOR_H
#define IMPACTD_MONITOR_H

#include <stddef.h>

struct cfg;
struct level_snapshot;
struct monitor;

/*
 * Open c's driver and start reading it. c is copied. 0 with *out, or a
 * negative errno with the driver's message logged (log_last_error).
 */
int monitor_start(struct monitor **out, const struct cfg *c);
/* Stop reading, close the device, free. NULL is a no-op. */
void monitor_stop(struct monitor *m);
/*
 * The last second read, oldest bucket first; n = 0 before the first
 * bucket. Returns 0, or the reading's negative errno once it failed for
 * good (the device answers but cannot be read), its message in why [len].
 */
int monitor_get_level(struct monitor *m, struct level_snapshot *out, char *why, size_t len);

#endif
