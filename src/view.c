/*
 * view.c - a hit cut down for a screen (see view.h).
 */
#include "view.h"
#include "json.h"

#include <math.h>

/* Lines shown: up to fmax, at most nb. */
static size_t top_line(const struct view *v, size_t nb)
{
	size_t top = v->df > 0 ? (size_t)floor(v->fmax / v->df) + 1 : nb;

	return top > nb ? nb : top;
}

void view_fill(struct view *v, size_t ch, const float *rec, const double *hit, const double *avg,
	       size_t nb)
{
	size_t top = top_line(v, nb);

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

void view_fill_frf(struct view *v, size_t ch, const double *h1, const double *coh, size_t nb)
{
	size_t top = top_line(v, nb);

	v->frf = 1;
	for (size_t b = 0; b < VIEW_POINTS; b++) {
		size_t f0 = b * top / VIEW_POINTS, f1 = (b + 1) * top / VIEW_POINTS;
		float h = NAN, g = NAN;

		if (f1 == f0 && f0 < top)
			f1 = f0 + 1;
		for (size_t f = f0; f < f1 && f < top; f++) {	/* its largest |H1|, its worst coherence */
			h = isnan(h) || h1[f] > h ? (float)h1[f] : h;
			g = isnan(g) || coh[f] < g ? (float)coh[f] : g;
		}
		v->h1[ch][b] = h;
		v->coh[ch][b] = g;
	}
}

void view_fill_band(struct view *v, const double *a, size_t nb)
{
	size_t top = top_line(v, nb), at = 1;

	v->band_hz = NAN;
	for (size_t k = 1; k < top; k++)	/* the top, above DC */
		at = a[k] > a[at] ? k : at;
	for (size_t k = at + 1; k < top; k++)
		if (a[k] < a[at] * pow(10.0, -10.0 / 20)) {
			v->band_hz = (double)k * v->df;
			return;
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
		if (v->frf) {
			array(out, "h1", v->h1[c]);
			array(out, "coherence", v->coh[c]);
		}
		fputs(",\"peaks\":[", out);
		for (size_t i = 0; i < v->npeaks[c]; i++) {
			const struct view_peak *p = &v->peak[c][i];

			fprintf(out, "%s{\"kind\":\"%s\",\"frequency_hz\":%.2f,\"level_db\":%.1f,"
				"\"damping_ratio\":", i ? "," : "", p->antiresonance ? "antiresonance" : "peak",
				p->frequency, p->level_db);
			json_num(out, p->damping);
			fputc('}', out);
		}
		fputs("]}", out);
	}
	fputs("],\"force_channel\":", out);
	json_str_or_null(out, v->force_ch >= 0 ? v->name[v->force_ch] : NULL);
	fputs(",\"usable_band_hz\":", out);
	json_num(out, v->band_hz);
	fputs(",\"predictions\":[", out);
	for (size_t i = 0; i < v->npred; i++)
		fprintf(out, "%s{\"direction\":\"%s\",\"n\":%d,\"frequency_hz\":%.2f}", i ? "," : "",
			v->pred[i].axial ? "axial" : "radial", v->pred[i].n, v->pred[i].frequency);
	fputc(']', out);
}
