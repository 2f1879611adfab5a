/* FMI 2.0 logger callback for the vbi importer.
 *
 * fmi2CallbackLogger is variadic (printf-style: the FMU passes a format string and its arguments).
 * Stable Rust cannot define a variadic function, so this shim receives the call, formats the message
 * with vsnprintf and hands the finished text to a non-variadic Rust sink. The sink and its context
 * travel in the componentEnvironment pointer, so no symbol is exported from Rust.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>

typedef void (*vbi_log_sink)(void *ctx, const char *instance, int status, const char *category,
                             const char *message);

typedef struct {
    vbi_log_sink sink;
    void *ctx;
} vbi_log_env;

void vbi_fmi2_logger(void *env, const char *instance, int status, const char *category,
                     const char *format, ...) {
    vbi_log_env *e = (vbi_log_env *)env;
    if (e == NULL || e->sink == NULL) {
        return;
    }
    if (format == NULL) {
        e->sink(e->ctx, instance, status, category, "");
        return;
    }
    char small[512];
    va_list ap;
    va_start(ap, format);
    va_list ap2;
    va_copy(ap2, ap);
    int n = vsnprintf(small, sizeof small, format, ap);
    va_end(ap);
    if (n < 0) {
        va_end(ap2);
        e->sink(e->ctx, instance, status, category, format);
        return;
    }
    if ((size_t)n < sizeof small) {
        va_end(ap2);
        e->sink(e->ctx, instance, status, category, small);
        return;
    }
    char *big = (char *)malloc((size_t)n + 1);
    if (big == NULL) {
        va_end(ap2);
        e->sink(e->ctx, instance, status, category, small); /* truncated, but never lost */
        return;
    }
    vsnprintf(big, (size_t)n + 1, format, ap2);
    va_end(ap2);
    e->sink(e->ctx, instance, status, category, big);
    free(big);
}
