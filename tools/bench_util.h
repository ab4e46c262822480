/*
 * bench_util.h - what make bench's parts share: timing a child, its
 * peak memory and CPU, a generated recording, one number from SQL.
 */
#ifndef IMPACTD_BENCH_UTIL_H
#define IMPACTD_BENCH_UTIL_H

#include <sys/resource.h>

/* CLOCK_MONOTONIC [s]. */
double now(void);
/* Run argv, stdout to /dev/null, stderr to err_path (NULL: inherited); exits on failure. */
double spawn_wait(char *const argv[], const char *err_path, struct rusage *ru);
/* Run argv; returns wall seconds, *rss_kib the child's peak RSS. */
double run(char *const argv[], long *rss_kib);
/* Run argv with stderr into err_path; returns wall seconds, *cpu_s user + system. */
double run_cpu(char *const argv[], const char *err_path, double *cpu_s);
/*
 * A genfix spec at path for out: seconds of nch channels (2: radial and
 * axial; more: their copies) at 51.2 kHz, format "flac24" or "wav24", ten
 * modes, a hit every 2 s.
 */
void make_spec(const char *path, const char *out, double seconds, int nch, const char *format);
/* Remove the database at path and its -wal and -shm files: the next run starts a new one. */
void remove_db(const char *path);
/* One integer from the database at path (-1 when none). */
long long sql_int(const char *path, const char *sql);

#endif
