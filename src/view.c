/*
 * view.c - a hit cut down for a screen (see view.h).
 */
#include "view.h"
#include "json.h"

#include <math.h>

void view_fill(struct view *v, size_t ch, const float *rec, const double *hit, const double *avg,
	       size_t nb)
{
	size_t top = v->df > 0 ? (size_t)floor(v->fmax / v->df) + 1 : nb;

	if (top > nb)
		top = nb;
	for (size_t b = 0; b < VIEW_POINTS; b++) {
		size_t k0 = b * v->block / VIEW_POINTS, k1 = (b + 1) * v->block / VIEW_POINTS;
		size_t f0 = b * top / VIEW_POINTS, f1 = (b + 1) * top / VIEW_POINTS;
		float lo = INFINITY, hi = -INFINITY, h = NAN, a = NAN;

		if (k1 == k0 && k0 < v->block)
			k1 = k0 + 1;
		for (size_t k = k0; k < k1 && k < v->block; k++) {
			lo = rec[k] < lo ? rec[k] : lo;
			hi = rec[k] > hi ? rec[k] : hi;
		}
		if (f1 == f0 && f0 < top)
			f1 = f0 + 1;
		for (size_t f = f0; f < f1 && f < top; f++) {	/* a bucket shows its largest line */
			h = isnan(h) || hit[f] > h ? (float)hit[f] : h;
			if (avg)
				a = isnan(a) || avg[f] > a ? (float)avg[f] : a;
		}
		v->lo[ch][b] = lo;
		v->hi[ch][b] = hi;
		v->hit[ch][b] = h;
		v->avg[ch][b] = a;
	}
}

static void array(FILE *out, const char *key, const float *x)
{
	fprintf(out, ",\"%s\":[", key);
	for (size_t i = 0; i < VIEW_POINTS; i++) {	/* 5 digits: a screen's worth */
		fputs(i ? "," : "", out);
		if (isfinite(x[i]))
			fprintf(out, "%.5g", (double)x[i]);
		else
			fputs("null", out);
	}
	fputc(']', out);
}

void view_write_json(FILE *out, const struct view *v)
{
	fprintf(out, "\"index\":%d,\"verdict\":", v->index);
	json_str(out, v->verdict);
	fputs(",\"time_s\":", out);
	json_num(out, v->time_s);
	fputs(",\"double_hit_ratio\":", out);
	json_num(out, v->ratio);
	fputs(",\"second_hit_ms\":", out);
	json_num(out, v->second_ms);
	fprintf(out, ",\"rate\":%.10g,\"block\":%zu,\"pretrigger\":%zu,\"points\":%d,\"df\":%.10g,"
		"\"fmax\":%.10g,\"channels\":[", v->rate, v->block, v->pre, VIEW_POINTS, v->df, v->fmax);
	for (size_t c = 0; c < v->nch; c++) {
		fputs(c ? ",{\"name\":" : "{\"name\":", out);
		json_str(out, v->name[c]);
		fputs(",\"unit\":", out);
		json_str(out, v->unit[c]);
		fputs(",\"peak_fraction\":", out);
		json_num(out, v->peak_fraction[c]);
		array(out, "min", v->lo[c]);
		array(out, "max", v->hi[c]);
		array(out, "spectrum", v->hit[c]);
		array(out, "average", v->avg[c]);
		fputc('}', out);
	}
	fputc(']', out);
}
