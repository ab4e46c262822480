/*
 * schema.h - the store's SQL schema, as the migrations that build it.
 *
 * The schema is never written whole: migration v takes a database from
 * user_version v to v + 1, and a new database runs them all, so an old
 * store and a new one end with the same tables, views and indexes. This
 * module is SQL text only; store.c runs it, in one transaction, with the
 * SQL functions it calls (store_records.c). Constant
 * data: any thread.
 */
#ifndef IMPACTD_SCHEMA_H
#define IMPACTD_SCHEMA_H

#define SCHEMA_VERSION 11	/* the user_version of a database this program writes */

/* The SQL that takes a database from version from (0 <= from < SCHEMA_VERSION) to from + 1. */
const char *schema_migration(int from);

#endif
