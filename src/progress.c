/*
 * progress.c - one line of progress on a terminal (see progress.h).
 */
#include "progress.h"

#include <time.h>
#include <unistd.h>

#define BAR 24				/* cells of the bar */

static double mono_s(void)
{
	struct timespec t;

	clock_gettime(CLOCK_MONOTONIC, &t);
	return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

void progress_begin(struct progress *p, bool quiet)
{
	p->out = !quiet && isatty(STDERR_FILENO) ? stderr : NULL;
	p->t0 = mono_s();
	p->drawn = false;
}

void progress_update(struct progress *p, const struct progress_state *s)
{
	double t = mono_s() - p->t0, frac;
	char bar[BAR + 1];

	if (p->out == NULL || t < PROGRESS_DELAY_S)
		return;
	frac = s->fraction < 0 ? 0 : s->fraction > 1 ? 1 : s->fraction;
	for (int i = 0; i < BAR; i++)
		bar[i] = i < (int)(frac * BAR + 0.5) ? '#' : '.';
	bar[BAR] = '\0';
	fprintf(p->out, "\r\033[K[%s] %3.0f %%", bar, 100 * frac);
	if (s->total > 1)
		fprintf(p->out, "  %zu/%zu", s->done, s->total);
	fprintf(p->out, "  %.1f M frames  %ld hit%s", (double)s->frames / 1e6, s->hits,
		s->hits == 1 ? "" : "s");
	if (s->rate > 0 && t > 0)
		fprintf(p->out, "  %.0f x real time", (double)s->frames / s->rate / t);
	fflush(p->out);
	p->drawn = true;
}

void progress_end(struct progress *p)
{
	if (p->out && p->drawn) {
		fputs("\r\033[K", p->out);
		fflush(p->out);
	}
	p->drawn = false;
}
