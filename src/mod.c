/*
 * mod.c - the parts loaded when used (see mod.h).
 */
#include "mod.h"
#include "log.h"

#include <dlfcn.h>
#include <errno.h>
#include <limits.h>
#include <pthread.h>
#include <stdio.h>
#include <string.h>
#include <unistd.h>

static pthread_mutex_t mod_lock = PTHREAD_MUTEX_INITIALIZER;

int mod_exe_dir(char *dir, size_t size)
{
	ssize_t n = readlink("/proc/self/exe", dir, size - 1);
	char *slash;

	if (n <= 0 || (size_t)n >= size - 1)
		return -ENOENT;
	dir[n] = '\0';
	if ((slash = strrchr(dir, '/')) == NULL)
		return -ENOENT;
	*slash = '\0';
	return 0;
}

int mod_get(const char *name, const char *symbol, const void **out)
{
	static const char *const where[] = { "%s/../lib/impactd/%s.so", "%s/lib/impactd/%s.so" };
	/* under mod_lock: no thread's stack holds paths */
	static char dir[PATH_MAX], path[PATH_MAX + 64], why[2][PATH_MAX + 128];
	const void *table = NULL;

	pthread_mutex_lock(&mod_lock);
	if (mod_exe_dir(dir, sizeof(dir)) < 0) {
		pthread_mutex_unlock(&mod_lock);
		log_err("cannot load the %s part: the executable's directory is unknown", name);
		return -ELIBACC;
	}
	for (size_t i = 0; i < 2 && table == NULL; i++) {
		void *h;

		snprintf(path, sizeof(path), where[i], dir, name);
		/* RTLD_NOW: a symbol the part needs and the program lacks fails here, not later */
		if ((h = dlopen(path, RTLD_NOW | RTLD_LOCAL)) == NULL) {
			snprintf(why[i], sizeof(why[i]), "%s", dlerror());
		} else if ((table = dlsym(h, symbol)) == NULL) {
			snprintf(why[i], sizeof(why[i]), "%s has no %s", path, symbol);
			dlclose(h);
		}
	}
	if (table == NULL)
		log_err("cannot load the %s part: %s; %s", name, why[0], why[1]);
	pthread_mutex_unlock(&mod_lock);
	if (table == NULL)
		return -ELIBACC;
	*out = table;		/* never closed: the part's code may run until exit */
	return 0;
}
