/*
 * store_read.c - reading stored runs (see store.h): runs, channels, hits,
 * peaks, spectrum lines, predictions and records, through the statements
 * store_open prepared. It never writes.
 */
#include "store_int.h"
#include "log.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* ---- reading ---------------------------------------------------------- */

void store_int_text_col(sqlite3_stmt *q, int i, char *dst, size_t len)
{
	const unsigned char *t = sqlite3_column_text(q, i);

	snprintf(dst, len, "%s", t ? (const char *)t : "");
}

double store_int_real_col(sqlite3_stmt *q, int i)
{
	return sqlite3_column_type(q, i) == SQLITE_NULL ? NAN : sqlite3_column_double(q, i);
}

static void read_run(sqlite3_stmt *q, struct store_run *r)
{
	memset(r, 0, sizeof(*r));
	r->id = sqlite3_column_int64(q, 0);
	r->parent_id = sqlite3_column_int64(q, 1);
	store_int_text_col(q, 2, r->wheel, sizeof(r->wheel));
	store_int_text_col(q, 3, r->started_at, sizeof(r->started_at));
	store_int_text_col(q, 4, r->source, sizeof(r->source));
	store_int_text_col(q, 5, r->source_sha256, sizeof(r->source_sha256));
	r->sample_rate = sqlite3_column_double(q, 6);
	r->block = sqlite3_column_int64(q, 7);
	r->frames = sqlite3_column_int64(q, 8);
	store_int_text_col(q, 9, r->window, sizeof(r->window));
	r->exp_decay = sqlite3_column_double(q, 10);
	r->force_window = sqlite3_column_double(q, 11);
	r->averages_target = sqlite3_column_int64(q, 12);
	r->accepted = sqlite3_column_int64(q, 13);
	r->rejected = sqlite3_column_int64(q, 14);
	store_int_text_col(q, 15, r->program_version, sizeof(r->program_version));
	store_int_text_col(q, 16, r->operator_, sizeof(r->operator_));
	store_int_text_col(q, 17, r->notes, sizeof(r->notes));
	store_int_text_col(q, 18, r->recording, sizeof(r->recording));
	store_int_text_col(q, 19, r->stored_at, sizeof(r->stored_at));
	store_int_text_col(q, 20, r->uuid, sizeof(r->uuid));
	store_int_text_col(q, 21, r->stand, sizeof(r->stand));
}

int store_int_read_end(struct store *st, sqlite3_stmt *q, int rc, int stop)
{
	sqlite3_reset(q);
	sqlite3_clear_bindings(q);
	if (stop)
		return stop;
	return rc == SQLITE_DONE ? 0 : store_int_fail(st, rc, "cannot read");
}

int store_foreach_run(struct store *st, const struct store_filter *f, store_run_cb cb, void *ctx)
{
	sqlite3_stmt *q = st->q[Q_RUN_ALL];
	struct store_run r;
	int rc, stop = 0;

	if (f && f->wheel)
		sqlite3_bind_text(q, 1, f->wheel, -1, SQLITE_STATIC);
	if (f && f->since)
		sqlite3_bind_text(q, 2, f->since, -1, SQLITE_STATIC);
	if (f && f->until)
		sqlite3_bind_text(q, 3, f->until, -1, SQLITE_STATIC);
	if (f && f->source)
		sqlite3_bind_text(q, 4, f->source, -1, SQLITE_STATIC);
	while (!stop && (rc = sqlite3_step(q)) == SQLITE_ROW) {
		read_run(q, &r);
		stop = cb(ctx, &r);
	}
	return store_int_read_end(st, q, rc, stop);
}

/* A run that is not there: said once, here. */
static int no_run(int64_t id)
{
	log_err("no run %lld in the database", (long long)id);
	return -ENOENT;
}

int store_get_run(struct store *st, int64_t id, struct store_run *r)
{
	sqlite3_stmt *q = st->q[Q_RUN_ONE];
	int rc;

	sqlite3_bind_int64(q, 1, id);
	rc = sqlite3_step(q);
	if (rc == SQLITE_ROW) {
		read_run(q, r);
		return store_int_read_end(st, q, SQLITE_DONE, 0);
	}
	rc = store_int_read_end(st, q, rc, 0);
	return rc < 0 ? rc : no_run(id);
}

int store_get_config(struct store *st, int64_t id, char *buf, size_t len)
{
	sqlite3_stmt *q = st->q[Q_RUN_CFG];
	int rc;

	sqlite3_bind_int64(q, 1, id);
	rc = sqlite3_step(q);
	if (rc == SQLITE_ROW) {
		store_int_text_col(q, 0, buf, len);
		return store_int_read_end(st, q, SQLITE_DONE, 0);
	}
	rc = store_int_read_end(st, q, rc, 0);
	return rc < 0 ? rc : no_run(id);
}

int store_get_channels(struct store *st, int64_t run, struct store_channel *out, size_t max)
{
	sqlite3_stmt *q = st->q[Q_CHAN_SEL];
	size_t n = 0;
	int rc;

	sqlite3_bind_int64(q, 1, run);
	while ((rc = sqlite3_step(q)) == SQLITE_ROW && n < max) {
		struct store_channel *c = &out[n++];

		c->position = sqlite3_column_int(q, 0);
		store_int_text_col(q, 1, c->name, sizeof(c->name));
		c->file_index = sqlite3_column_int(q, 2);
		c->force = sqlite3_column_int(q, 3) != 0;
		c->sensitivity = sqlite3_column_double(q, 4);
		c->noise_floor = store_int_real_col(q, 5);
	}
	if (rc == SQLITE_ROW)
		rc = SQLITE_DONE;
	rc = store_int_read_end(st, q, rc, 0);
	return rc < 0 ? rc : (int)n;
}

int store_get_gap_count(struct store *st, int64_t run)
{
	sqlite3_stmt *q = st->q[Q_GAP_CNT];
	int rc, n = 0;

	sqlite3_bind_int64(q, 1, run);
	if ((rc = sqlite3_step(q)) == SQLITE_ROW) {
		n = sqlite3_column_int(q, 0);
		rc = SQLITE_DONE;
	}
	rc = store_int_read_end(st, q, rc, 0);
	return rc < 0 ? rc : n;
}

int store_foreach_hit(struct store *st, int64_t run, store_hit_cb cb, void *ctx)
{
	sqlite3_stmt *q = st->q[Q_HIT_SEL];
	int rc, stop = 0;
	char reason[32], overrode[32];
	double peak[STORE_MAX_HIT_CHANNELS];

	sqlite3_bind_int64(q, 1, run);
	while (!stop && (rc = sqlite3_step(q)) == SQLITE_ROW) {
		struct store_hit h = { 0 };

		h.index = sqlite3_column_int(q, 0);
		h.sample_index = sqlite3_column_int64(q, 1);
		h.time_s = sqlite3_column_double(q, 2);
		h.accepted = sqlite3_column_int(q, 3) != 0;
		store_int_text_col(q, 4, reason, sizeof(reason));
		h.reason = sqlite3_column_type(q, 4) == SQLITE_NULL ? NULL : reason;
		h.double_hit_ratio = store_int_real_col(q, 5);
		store_int_text_col(q, 6, overrode, sizeof(overrode));
		h.overrode = sqlite3_column_type(q, 6) == SQLITE_NULL ? NULL : overrode;
		h.second_hit_ms = store_int_real_col(q, 7);
		h.double_hit_score = store_int_real_col(q, 8);
		if (sqlite3_column_type(q, 9) != SQLITE_NULL) {	/* each channel's, in order */
			const char *t = (const char *)sqlite3_column_text(q, 9);
			char *end;

			while (h.nch < STORE_MAX_HIT_CHANNELS && *t) {
				peak[h.nch] = strtod(t, &end);
				if (end == t)
					break;
				h.nch++;
				t = end;
			}
			h.peak = h.nch ? peak : NULL;
		}
		stop = cb(ctx, &h);
	}
	return store_int_read_end(st, q, rc, stop);
}

int store_foreach_peak(struct store *st, int64_t run, const char *channel, store_peak_cb cb,
		       void *ctx)
{
	sqlite3_stmt *q = st->q[channel ? Q_PEAK_SEL_CH : Q_PEAK_SEL];
	int rc, stop = 0;
	char name[64];

	sqlite3_bind_int64(q, 1, run);
	if (channel)
		sqlite3_bind_text(q, 2, channel, -1, SQLITE_STATIC);
	while (!stop && (rc = sqlite3_step(q)) == SQLITE_ROW) {
		struct store_peak p;

		store_int_text_col(q, 0, name, sizeof(name));
		p.channel = name;
		p.antiresonance = sqlite3_column_int(q, 1) != 0;
		p.frequency_hz = sqlite3_column_double(q, 2);
		p.level_db = sqlite3_column_double(q, 3);
		p.damping_ratio = store_int_real_col(q, 4);
		p.coherence = store_int_real_col(q, 5);
		p.prominence_db = sqlite3_column_double(q, 6);
		stop = cb(ctx, &p);
	}
	return store_int_read_end(st, q, rc, stop);
}

int store_foreach_line(struct store *st, int64_t run, const char *channel, const char *quantity,
		       double flo, double fhi, store_line_cb cb, void *ctx)
{
	sqlite3_stmt *q = st->q[Q_LINE_SEL];
	int rc, stop = 0;

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_text(q, 2, channel, -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 3, quantity, -1, SQLITE_STATIC);
	sqlite3_bind_double(q, 4, flo);
	sqlite3_bind_double(q, 5, fhi);
	while (!stop && (rc = sqlite3_step(q)) == SQLITE_ROW)
		stop = cb(ctx, sqlite3_column_double(q, 0), sqlite3_column_double(q, 1),
			  store_int_real_col(q, 2), store_int_real_col(q, 3));
	return store_int_read_end(st, q, rc, stop);
}

int store_foreach_prediction(struct store *st, int64_t run, store_prediction_cb cb, void *ctx)
{
	sqlite3_stmt *q = st->q[Q_PRED_SEL];
	int rc, stop = 0;

	sqlite3_bind_int64(q, 1, run);
	while (!stop && (rc = sqlite3_step(q)) == SQLITE_ROW) {
		struct store_prediction p = {
			.axial = sqlite3_column_int(q, 0) != 0, .n = sqlite3_column_int(q, 1),
			.hub = sqlite3_column_int(q, 2) != 0, .torsion = sqlite3_column_int(q, 3) != 0,
			.frequency_hz = sqlite3_column_double(q, 4),
		};

		stop = cb(ctx, &p);
	}
	return store_int_read_end(st, q, rc, stop);
}

int store_foreach_spectrum(struct store *st, int64_t run, store_spectrum_cb cb, void *ctx)
{
	sqlite3_stmt *q = st->q[Q_SPEC_SEL];
	int rc, stop = 0;
	char ch[64], qty[64], unit[32];

	sqlite3_bind_int64(q, 1, run);
	while (!stop && (rc = sqlite3_step(q)) == SQLITE_ROW) {
		store_int_text_col(q, 0, ch, sizeof(ch));
		store_int_text_col(q, 1, qty, sizeof(qty));
		store_int_text_col(q, 2, unit, sizeof(unit));
		stop = cb(ctx, ch, qty, unit, sqlite3_column_double(q, 3));
	}
	return store_int_read_end(st, q, rc, stop);
}

int store_has_spectrum(struct store *st, int64_t run, const char *channel, const char *quantity)
{
	sqlite3_stmt *q = st->q[Q_LINE_HAS];
	int rc;

	sqlite3_bind_int64(q, 1, run);
	sqlite3_bind_text(q, 2, channel, -1, SQLITE_STATIC);
	sqlite3_bind_text(q, 3, quantity, -1, SQLITE_STATIC);
	rc = sqlite3_step(q);
	if (rc == SQLITE_ROW)
		return store_int_read_end(st, q, SQLITE_DONE, 0) < 0 ? -EIO : 1;
	rc = store_int_read_end(st, q, rc, 0);
	return rc < 0 ? rc : 0;
}
