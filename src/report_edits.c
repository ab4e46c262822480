/*
 * report_edits.c - the changes made to a stored run, as rows (see
 * report.h): each change is described once, for the table, CSV and JSON.
 */
#include "report.h"
#include "store.h"

#include <stdio.h>

static const struct report_col edit_cols[] = {
	{ "at", REPORT_STR, "%-20s", NULL, "changed (UTC)", 0 },
	{ "field", REPORT_STR, "%-6s", NULL, NULL, 0 },
	{ "old_value", REPORT_STR, "%-16s", NULL, "was", 0 },
	{ "new_value", REPORT_STR, "%s", NULL, "now", 0 },
};

static int one(void *arg, const struct store_edit *e)
{
	struct report_val v[] = {
		REPORT_STRV(e->at), REPORT_STRV(e->field),
		REPORT_STRV(e->old_value[0] ? e->old_value : NULL),
		REPORT_STRV(e->new_value[0] ? e->new_value : NULL),
	};

	report_row(arg, v);
	return 0;
}

int report_edits(struct store *st, int64_t run, enum report_fmt fmt, const char *indent, FILE *out)
{
	struct report_rows r;
	int rc;

	report_rows_begin(&r, out, fmt, edit_cols, REPORT_N(edit_cols));
	if (indent)
		r.indent = indent;
	if ((rc = store_foreach_edit(st, run, one, &r)) < 0)
		return rc;
	report_rows_end(&r, NULL);
	return r.n;
}
