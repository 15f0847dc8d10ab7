/* The typed boundary between fldisc's generated C loops and Python.
 *
 * Every entry point of runtime.c and digital.c takes one pointer to a struct declared here;
 * Python mirrors each struct with a ctypes.Structure and the status enum with an enum.IntEnum
 * (fldisc/simulation/cabi.py), and tests/test_cabi.py parses this header to check that both
 * agree field by field. Python checks every array at the boundary (dtype, C order, shape,
 * writeable for outputs) before it fills a struct.
 *
 * Conventions: N states, M inputs, NB = max(NF, 1) signs per row (the macros of common.c);
 * row-major arrays; "rows" R are independent trajectories, row r of an (R, ...) array at
 * offset r * (its row size). Optional arrays are NULL.
 */
#ifndef FLDISC_KERNEL_H
#define FLDISC_KERNEL_H

/* Why a loop stopped at a step (0: it ran to the end). */
typedef enum {
    FK_DONE = 0,          /* the loop reached step K */
    FK_NO_CONVERGENCE = 1, /* Newton's method for Phi^-1 did not converge */
    FK_SINGULAR = 2,      /* DPhi is singular along Newton's method */
    FK_NOT_FINITE = 3,    /* Phi is not real and finite along Newton's method */
    FK_DIVERGED = 4,      /* the state is not finite or exceeds its bound */
    FK_FACTOR = 5,        /* a factor of the singular set vanished or changed sign */
    FK_CONTROL = 6,       /* the control is not finite */
    FK_OTHER_COMPONENT = 7 /* Newton's root lies in another component of the regular set */
} fk_status;

/* The arguments of the loops closed_loop_rows, linear_loop_rows and digital_loop_rows. */
typedef struct {
    long rows;             /* R, the number of trajectories */
    long k0;               /* the first step (0: row 0 of X is set to the initial state) */
    long steps;            /* K, the last step */
    long every;            /* the storage stride */
    long substeps;         /* plant integrator substeps per held step (digital loop) */
    int with_base;         /* 1: the feedback acts at the base point Phi(y) = P z + PB v */
    double h;              /* the step */
    double stol;           /* tolerance of a vanishing factor, relative to 1 + max|x| */
    const double *params;  /* the parameter values (at least one entry) */
    const double *gain;    /* K, M x N */
    const double *offsets; /* c_k of a tracking law, steps x M, or NULL */
    const double *closed;  /* A_h + B_h K, N x N (linear loop) */
    const double *ah;      /* A_h, N x N (linear loop) */
    const double *bh;      /* B_h, N x M (linear loop) */
    const double *base_p;  /* P = (I - theta h A)^-1, N x N (with_base) */
    const double *base_pb; /* theta h P B, N x M (with_base) */
    const double *signs;   /* R x NB: the signs of the factors to keep */
    const double *bounds;  /* R: the divergence bounds */
    double *xc;            /* R x N: the states at k0 in; the last (or bad) states out */
    double *zc;            /* R x N: z = Phi(x) at k0 in and out (linear loop), or NULL */
    double *x_out;         /* R x L x N: the kept states */
    double *u_out;         /* R x (L - 1) x M: the kept controls */
    int *status;           /* R: an fk_status per row */
    long *kend;            /* R: the step each row reached */
} fk_loop_args;

/* The arguments of inverse_path: Phi^-1 continued along the rows of z from x0. */
typedef struct {
    long length;           /* L, the rows of z */
    const double *x0;      /* N: the start of Newton's method for the first row */
    const double *z;       /* L x N */
    const double *params;
    double *y;             /* L x N: the preimages */
    int *status;           /* 1: an fk_status for the first row not solved */
    long *solved;          /* 1: the number of rows solved */
} fk_path_args;

/* The arguments of digital_step: one held step of the digital loop. */
typedef struct {
    long substeps;
    double h;
    const double *x;       /* N */
    const double *mu;      /* M */
    const double *params;
    double *x_next;        /* N */
    int *status;           /* 1 */
} fk_step_args;

long closed_loop_rows(const fk_loop_args *a);
long linear_loop_rows(const fk_loop_args *a);
long inverse_path(const fk_path_args *a);
long digital_loop_rows(const fk_loop_args *a);
long digital_step(const fk_step_args *a);

#endif
