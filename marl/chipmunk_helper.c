/* Small loops over Chipmunk that would otherwise run in Python (marl/chipmunk_helper.py).
 *
 * This file needs no Chipmunk header and links against nothing: `use_chipmunk` hands it
 * Chipmunk's own functions as pointers, read at run time from pymunk's compiled module. Each
 * loop makes exactly the calls a Python loop over pymunk's cffi functions makes, in the same
 * order, so the numbers are the same to the bit; only the Python between the calls is gone.
 */

/* cdef: begin (marl/chipmunk_helper.py hands this block to cffi as the helper's interface) */
typedef struct { double x, y; } Vect; /* Chipmunk's cpVect: pymunk builds Chipmunk with doubles */

typedef struct {
    void (*space_step)(void *space, double dt);
    void (*set_position)(void *body, Vect value);
    Vect (*get_position)(void *body);
    Vect (*get_velocity)(void *body);
    void (*arbiter_shapes)(void *arbiter, void **a, void **b);
    void *(*shape_body)(void *shape);
    void (*set_velocity)(void *body, Vect value);
    double (*get_angle)(void *body);
} Chipmunk;

/* An arena's agents (their bodies) and the collisions each has begun. */
typedef struct {
    long n;
    void *const *bodies;
    long long *counts;
} Counters;

void use_chipmunk(const Chipmunk *functions);
void set_positions(void *const *bodies, const double *xy, long n);
void step_spaces(void *const *spaces, long n, long substeps, double dt);
void drive_velocities(void *const *bodies, void *const *controls, const double *v, const unsigned char *hold,
                      const double *held, long n);
void read_states(void *const *bodies, long n, double *out);
void count_first(void *arbiter, void *space, void *data);
void count_both(void *arbiter, void *space, void *data);
/* cdef: end */

static Chipmunk cp;

void use_chipmunk(const Chipmunk *functions) { cp = *functions; }

/* --- the batch physics of marl/batch_physics.py ------------------------------------------ */

/* Put body i at (xy[2i], xy[2i+1]) for each of the n bodies. */
void set_positions(void *const *bodies, const double *xy, long n) {
    for (long i = 0; i < n; i++) {
        Vect p = {xy[2 * i], xy[2 * i + 1]};
        cp.set_position(bodies[i], p);
    }
}

/* Advance each of the n spaces by `substeps` steps of dt, one space after the other. */
void step_spaces(void *const *spaces, long n, long substeps, double dt) {
    for (long k = 0; k < n; k++)
        for (long s = 0; s < substeps; s++)
            cp.space_step(spaces[k], dt);
}

/* Each of the n control bodies to its agent's position, moving at (v[2i], v[2i+1]); where hold[i],
 * parked at (held[2i], held[2i+1]) at rest instead (Arena.drive_with_velocity, then its pins). */
void drive_velocities(void *const *bodies, void *const *controls, const double *v, const unsigned char *hold,
                      const double *held, long n) {
    for (long i = 0; i < n; i++) {
        cp.set_position(controls[i], cp.get_position(bodies[i]));
        Vect velocity = {v[2 * i], v[2 * i + 1]};
        cp.set_velocity(controls[i], velocity);
        if (hold[i]) {
            Vect at = {held[2 * i], held[2 * i + 1]};
            Vect rest = {0.0, 0.0};
            cp.set_position(controls[i], at);
            cp.set_velocity(controls[i], rest);
        }
    }
}

/* out[5i .. 5i+4] = x, y, vx, vy, angle of body i, for each of the n bodies (Arena.body_states' rows). */
void read_states(void *const *bodies, long n, double *out) {
    for (long i = 0; i < n; i++) {
        Vect p = cp.get_position(bodies[i]);
        Vect v = cp.get_velocity(bodies[i]);
        out[5 * i] = p.x;
        out[5 * i + 1] = p.y;
        out[5 * i + 2] = v.x;
        out[5 * i + 3] = v.y;
        out[5 * i + 4] = cp.get_angle(bodies[i]);
    }
}

/* --- collision counters of marl/arena.py --------------------------------------------------- */

static void count_body(const Counters *c, void *body) {
    for (long i = 0; i < c->n; i++)
        if (c->bodies[i] == body) {
            c->counts[i] += 1;
            return;
        }
}

/* Begin callbacks (pymunk 7's signature: no return value, the collision proceeds). */
void count_first(void *arbiter, void *space, void *data) {
    void *a, *b;
    cp.arbiter_shapes(arbiter, &a, &b);
    count_body((const Counters *)data, cp.shape_body(a));
}

void count_both(void *arbiter, void *space, void *data) {
    void *a, *b;
    cp.arbiter_shapes(arbiter, &a, &b);
    count_body((const Counters *)data, cp.shape_body(a));
    count_body((const Counters *)data, cp.shape_body(b));
}
