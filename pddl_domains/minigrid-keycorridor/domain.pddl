; MiniGrid KeyCorridor: a hallway with rooms on both sides; the ball lies behind the one
; locked door, its key in another room, and more closed doors (some between side rooms)
; keep every room reachable. Rooms and doors are objects, and which doors exist, which
; is locked and where the ball is are the layout's static facts: the problem is rebuilt
; from each new layout (sb3_prl.envs.minigrid_keycorridor.keycorridor_problem_text).
; STRIPS + typing only (pyperplan has no negative preconditions).
;
; Places: a room, or a doorway (standing on a door cell). A door is exactly one of
; locked, closed or open. The agent faces exactly one thing: a door, the key, the ball
; or `nothing` (anything else); every move names what it turns away from, so plans never
; count on a view the agent has left. Facing a door counts when facing it is useful: the
; locked door with the key in hand, the door it locked (once open) with free hands, any
; other door always; so the agent can turn away from the door it has just unlocked to
; put the key down without the symbolic state changing. The key matters only while its
; door is locked: then (key-in ?r) says where it lies.
(define (domain minigrid-keycorridor)
  (:requirements :strips :typing)
  (:types room thing - object door - thing)
  (:constants key ball nothing - thing)
  (:predicates
    (in ?r - room)
    (in-doorway ?d - door)
    (facing ?t - thing)
    (locked ?d - door)
    (closed ?d - door)
    (open ?d - door)
    (hands-free)
    (carrying-key)
    (carrying-ball)
    (key-in ?r - room)
    (door-of ?d - door ?r - room)
    (plain-door ?d - door)
    (lock-door ?d - door)
    (ball-in ?r - room)
    (roomy ?r - room))

  (:action go-to-closed-door
    :parameters (?d - door ?r - room ?t - thing)
    :precondition (and (in ?r) (door-of ?d ?r) (plain-door ?d) (closed ?d) (facing ?t))
    :effect (and (not (facing ?t)) (facing ?d)))

  (:action go-to-open-door
    :parameters (?d - door ?r - room ?t - thing)
    :precondition (and (in ?r) (door-of ?d ?r) (plain-door ?d) (open ?d) (facing ?t))
    :effect (and (not (facing ?t)) (facing ?d)))

  (:action go-to-locked-door
    :parameters (?d - door ?r - room ?t - thing)
    :precondition (and (in ?r) (door-of ?d ?r) (locked ?d) (carrying-key) (facing ?t))
    :effect (and (not (facing ?t)) (facing ?d)))

  (:action go-to-unlocked-door
    :parameters (?d - door ?r - room ?t - thing)
    :precondition (and (in ?r) (door-of ?d ?r) (lock-door ?d) (open ?d) (hands-free) (facing ?t))
    :effect (and (not (facing ?t)) (facing ?d)))

  (:action go-to-relocked-door
    :parameters (?d - door ?r - room ?t - thing)
    :precondition (and (in ?r) (door-of ?d ?r) (lock-door ?d) (closed ?d) (hands-free) (facing ?t))
    :effect (and (not (facing ?t)) (facing ?d)))

  (:action open-door
    :parameters (?d - door)
    :precondition (and (facing ?d) (closed ?d))
    :effect (and (open ?d) (not (closed ?d))))

  (:action close-door
    :parameters (?d - door)
    :precondition (and (facing ?d) (open ?d))
    :effect (and (closed ?d) (not (open ?d))))

  ; With the key still in hand, the door just unlocked no longer counts as faced.
  (:action unlock
    :parameters (?d - door)
    :precondition (and (facing ?d) (locked ?d) (carrying-key))
    :effect (and (open ?d) (not (locked ?d)) (not (facing ?d)) (facing nothing)))

  (:action enter-doorway
    :parameters (?d - door ?r - room)
    :precondition (and (facing ?d) (open ?d) (in ?r) (door-of ?d ?r))
    :effect (and (in-doorway ?d) (not (in ?r)) (not (facing ?d)) (facing nothing)))

  (:action leave-doorway
    :parameters (?d - door ?r - room)
    :precondition (and (in-doorway ?d) (door-of ?d ?r) (facing nothing))
    :effect (and (in ?r) (not (in-doorway ?d))))

  (:action go-to-key
    :parameters (?r - room ?t - thing)
    :precondition (and (in ?r) (key-in ?r) (hands-free) (facing ?t))
    :effect (and (not (facing ?t)) (facing key)))

  (:action pick-up-key
    :parameters (?r - room)
    :precondition (and (facing key) (key-in ?r) (hands-free))
    :effect (and (carrying-key) (not (key-in ?r)) (not (hands-free))
                 (not (facing key)) (facing nothing)))

  ; Once its door is unlocked the key is of no more use and leaves the symbolic state,
  ; whether the door stands open or was closed again with the key still in hand (without
  ; the second pair of actions that state has no plan: the door then counts as faced
  ; with free hands only). MiniGrid puts a key down on the free cell ahead only: in a
  ; room with floor to spare (roomy: a static fact of the layout; the one-cell hall of
  ; KeyCorridorS3R1 has none, nor has a one-cell side room), or from a doorway, where
  ; the cell the agent came from is free.
  (:action drop-key
    :parameters (?d - door ?r - room)
    :precondition (and (carrying-key) (lock-door ?d) (open ?d) (facing nothing)
                       (in ?r) (roomy ?r))
    :effect (and (hands-free) (not (carrying-key))))

  (:action drop-key-in-doorway
    :parameters (?d - door ?w - door)
    :precondition (and (carrying-key) (lock-door ?d) (open ?d) (facing nothing)
                       (in-doorway ?w))
    :effect (and (hands-free) (not (carrying-key))))

  (:action drop-key-by-closed-door
    :parameters (?d - door ?r - room)
    :precondition (and (carrying-key) (lock-door ?d) (closed ?d) (facing nothing)
                       (in ?r) (roomy ?r))
    :effect (and (hands-free) (not (carrying-key))))

  (:action drop-key-in-doorway-by-closed-door
    :parameters (?d - door ?w - door)
    :precondition (and (carrying-key) (lock-door ?d) (closed ?d) (facing nothing)
                       (in-doorway ?w))
    :effect (and (hands-free) (not (carrying-key))))

  (:action go-to-ball
    :parameters (?r - room ?t - thing)
    :precondition (and (in ?r) (ball-in ?r) (hands-free) (facing ?t))
    :effect (and (not (facing ?t)) (facing ball)))

  ; A parameter, though one room has the ball: Fast Downward spells a ground action
  ; without arguments "(pick-up-ball )", pyperplan "(pick-up-ball)".
  (:action pick-up-ball
    :parameters (?r - room)
    :precondition (and (facing ball) (hands-free) (ball-in ?r))
    :effect (and (carrying-ball) (not (hands-free)) (not (facing ball)) (facing nothing))))
