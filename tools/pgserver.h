/*
 * pgserver.h - a PostgreSQL 15 server of one's own, for the tests and the
 * bench: initdb in a directory, listening on a Unix socket there only,
 * run as an unprivileged user (nobody when the caller is root: the server
 * refuses root), fsync off (its data is thrown away).
 */
#ifndef IMPACTD_PGSERVER_H
#define IMPACTD_PGSERVER_H

#include <stddef.h>

/*
 * Make and start the server in dir (its data dir/pgdata, its socket in
 * dir/pgsock, its log dir/pg.log); its URL into url [len]. Returns 0, -1
 * when the server's programs are not installed, -2 when it would not
 * start (see the log).
 */
int pgserver_start(const char *dir, char *url, size_t len);
/* Start it again on its data after pgserver_stop. 0 or -2. */
int pgserver_resume(const char *dir);
/* Stop it (fast: open sessions are cut). */
void pgserver_stop(const char *dir);

#endif
