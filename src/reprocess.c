/*
 * reprocess.c - a stored run's records analysed again (see reprocess.h).
 */
#include "reprocess.h"
#include "vec.h"
#include "cfg.h"
#include "detect.h"
#include "log.h"
#include "recblob.h"
#include "run_save.h"
#include "store.h"
#include "verdict.h"

#include <errno.h>
#include <stdlib.h>
#include <string.h>

/* The parent's hits, collected before any record is read (one statement at a time). */
struct phits {
	size_t n, cap;
	struct phit {
		int index;
		int64_t frame;
		double time_s;
		bool truncated;
		enum verdict_kind fixed;	/* a verdict kept: data_gap, an operator's */
		enum verdict_kind overrode;
	} *h;
};

static int take_parent_hit(void *arg, const struct store_hit *h)
{
	struct phits *p = arg;
	struct phit *q;

	if (vec_grow(&p->h, &p->cap, p->n, sizeof(*p->h), 256) < 0)
		return -ENOMEM;
	q = &p->h[p->n++];
	q->index = h->index;
	q->frame = h->sample_index;
	q->time_s = h->time_s;
	q->overrode = verdict_parse(h->overrode);
	q->truncated = verdict_parse(h->reason) == VERDICT_TRUNCATED;
	if (verdict_parse(h->reason) == VERDICT_DATA_GAP ||
	    verdict_parse(h->reason) == VERDICT_CONVERSION_CHANGED)
		q->fixed = verdict_parse(h->reason);	/* not one hit's data on one scale */
	else if (q->overrode == VERDICT_NONE)
		q->fixed = VERDICT_NONE;	/* judged again */
	else
		q->fixed = h->accepted ? VERDICT_ACCEPTED : verdict_parse(h->reason);
	return 0;
}

/* What the records were cut with must not change: name the first key that does. */
static const char *changed_key(const struct cfg *a, const struct cfg *b)
{
	if (a->acq.sample_rate != b->acq.sample_rate)
		return "[acquisition] sample_rate";
	if (a->acq.range_v != b->acq.range_v)
		return "[acquisition] range_v";
	if (a->an.block != b->an.block)
		return "[analysis] block";
	if (a->trig.pretrigger != b->trig.pretrigger)
		return "[trigger] pretrigger";
	if (a->nch != b->nch)
		return "[channel ...] sections";
	for (size_t i = 0; i < a->nch; i++)
		if (strcmp(a->ch[i].name, b->ch[i].name) != 0 || a->ch[i].index != b->ch[i].index ||
		    a->ch[i].kind != b->ch[i].kind || a->ch[i].sensitivity != b->ch[i].sensitivity)
			return "[channel ...] index or sensitivity";
	return NULL;
}

/* What rejudge reads a record with. */
struct reader {
	struct recblob *rb;
	uint8_t *blob;			/* [cap] */
	size_t cap;
	float *rec;			/* [nch * block] */
};

/* The parent's record of hit p into rd->rec, and kept for the new run as it is. */
static long read_record(struct store *st, int64_t parent, const struct phit *p, struct reader *rd,
			struct run_save *save, int64_t *start)
{
	size_t len;
	int rc = store_get_record(st, parent, p->index, start, rd->blob, rd->cap, &len);

	if (rc == -ENOENT)
		log_err("run %lld kept no record of hit %d ([store] keep_records was off)",
			(long long)parent, p->index);
	if (rc < 0)
		return rc;
	if (recblob_decode(rd->rb, rd->blob, len, rd->rec) < 0) {
		log_err("run %lld hit %d: the stored record is damaged, or not of this run's "
			"channels and block", (long long)parent, p->index);
		return -EPROTO;
	}
	return run_save_keep_blob(save, rd->blob, len);
}

/* Judge the parent's hits again from their records, in hit order. */
static int rejudge(struct store *st, int64_t parent, const struct phits *ph, struct verdict *v,
		   struct run_save *save, struct reader *rd)
{
	for (size_t i = 0; i < ph->n; i++) {
		const struct phit *p = &ph->h[i];
		struct detect_hit dh = {
			.trigger_frame = (uint64_t)p->frame, .time_s = p->time_s,
			.truncated = p->truncated, .data = p->truncated ? NULL : rd->rec,
		};
		long kept = -1;
		int rc;

		if (!dh.truncated && (kept = read_record(st, parent, p, rd, save, &dh.start_frame)) < -1)
			return (int)kept;
		if ((rc = verdict_add(v, &dh, p->fixed, p->overrode, kept)) < 0)
			return rc;
	}
	return 0;
}

int reprocess_run(struct store *st, int64_t parent, const struct cfg *c,
		  const struct cfg *parent_cfg, int64_t *run_id)
{
	struct verdict_params vp;
	struct phits ph = { 0 };
	struct store_run pr;
	struct verdict *v = NULL;
	struct run_save *save = NULL;
	struct reader rd = { 0 };
	const char *key;
	int rc;

	if ((key = changed_key(c, parent_cfg)) != NULL) {
		log_err("reprocess: %s cannot change: the stored records were cut with it", key);
		return -EINVAL;
	}
	if ((rc = store_get_run(st, parent, &pr)) < 0)
		return rc;
	verdict_params_init(&vp, c, false);
	if ((rc = verdict_create(&v, &vp)) < 0 || (rc = run_save_create(&save, c, NULL)) < 0 ||
	    (rc = recblob_create(&rd.rb, c->nch, c->an.block, c->acq.sample_rate)) < 0)
		goto out;
	rc = -ENOMEM;
	rd.cap = recblob_max_bytes(rd.rb);
	if ((rd.rec = malloc(sizeof(float) * c->nch * c->an.block)) == NULL ||
	    (rd.blob = malloc(rd.cap)) == NULL)
		goto out;
	if ((rc = store_foreach_hit(st, parent, take_parent_hit, &ph)) < 0 ||
	    (rc = rejudge(st, parent, &ph, v, save, &rd)) < 0)
		goto out;
	{	/* the same measurement, analysed again */
		struct run_save_meta m = {	/* its wheel, operator, notes and start; its own stored_at */
			.wheel = pr.wheel, .operator_ = pr.operator_, .notes = pr.notes,
			.source = pr.source, .source_sha256 = pr.source_sha256,
			.started_at = pr.started_at, .parent_id = pr.id, .stand = pr.stand,
			.sample_rate = c->acq.sample_rate, .frames = (uint64_t)pr.frames,
		};

		rc = run_save_write(save, st, v, &m, run_id);
	}
out:
	free(ph.h);
	free(rd.rec);
	free(rd.blob);
	recblob_destroy(rd.rb);
	run_save_destroy(save);
	verdict_destroy(v);
	return rc;
}
