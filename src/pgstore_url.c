/*
 * pgstore_url.c - what names a central store (see pgstore.h): apart from
 * the connection, so that the configuration's check and the daemon, which
 * hands the push to impactctl, do not bring libpq in.
 */
#include "pgstore.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>

bool pgstore_is_url(const char *s)
{
	return s && (strncmp(s, "postgresql://", 13) == 0 || strncmp(s, "postgres://", 11) == 0);
}

int pgstore_check_url(const char *url, char *why, size_t len)
{
	const char *auth, *at, *slash, *colon;

	if (!pgstore_is_url(url)) {
		snprintf(why, len, "not a PostgreSQL URL (postgresql://HOST/DB)");
		return -EINVAL;
	}
	auth = strstr(url, "://") + 3;
	at = strchr(auth, '@'), slash = strchr(auth, '/'), colon = strchr(auth, ':');
	if ((at && colon && colon < at && (!slash || at < slash)) || strstr(url, "password=")) {
		snprintf(why, len, "holds a password: put it in ~/.pgpass (or the file PGPASSFILE names) or "
			 "a service file (PGSERVICEFILE), and leave it out of the URL");
		return -EINVAL;
	}
	return 0;
}
