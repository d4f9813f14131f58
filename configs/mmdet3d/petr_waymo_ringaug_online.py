# PETR (mmdetection3d v1.4.0, projects/PETR) on Waymo's five-camera ring, trained with ringaug's
# recomposition ON-LINE: every epoch each training frame is recomposed anew inside the DataLoader
# workers by ringaug.mmdet3d.RingAugTransform (objects inserted, rig perturbed; the sample
# `ringaug epochs` would write for that key), instead of being read from pre-cached epochs.
#
# Everything but the train data and the schedule comes from petr_waymo_ringaug.py (the
# pre-cached config, "the base" below, through _base_): model, data preprocessor, classes,
# ranges, val/test pipeline and set, DumpResults evaluator, optimiser, runtime. Its comments say
# why each of those settings is what it is. Lines marked "Deviation:" differ from the base.
#
# Data:
#   <train_db>                     `ringaug build --out` (train): what the transform recomposes from
#   <data_root>/infos/train.json   `ringaug export --split train --db <train_db> --out <data_root>`:
#                                  one entry per frame, un-augmented; the transform keys on its
#                                  (context_name, timestamp) and replaces its views and labels
#   <val_root>/infos/val.json      `ringaug export --split val` of the val database, as in the base
#
# Run from an mmdetection3d v1.4.0 checkout with the ringaug package installed in the same Python
# (`pip install ./crates/python`), after editing the variables below:
#   python tools/train.py /path/to/ringaug/configs/mmdet3d/petr_waymo_ringaug_online.py
# then test / export-preds / eval exactly as for the base.
#
# The epoch: mmengine never tells a dataset or transform the epoch, and persistent workers are
# forked once. RingAugEpochHook (custom_hooks) writes runner.epoch into shared memory that
# `ringaug.mmdet3d` allocates when custom_imports imports it, in the main process before any
# worker is forked; the transform reads it for every sample. This needs the fork start method
# (the base's env_cfg.mp_cfg) and an epoch-based loop (below); the hook refuses anything else.
# tools/mmdet3d_check.py check e shows the epoch reaching two persistent workers.
#
# Variables of the base that only the pre-cached schedule uses (num_epochs_cached,
# samples_per_epoch, iters_per_epoch, max_iters, warmup_iters) are inherited but unused here.
# --cfg-options replaces keys after this file is evaluated (derived keys are not recomputed), e.g.
# `train_dataloader.dataset.pipeline.0.db=... train_dataloader.dataset.data_root=...`.
#
# On a CPU-only machine set model.use_grid_mask=False: PETR's GridMask calls .cuda().

_base_ = ['./petr_waymo_ringaug.py']

# ---- Variables ----
train_db = 'db/train/'  # `ringaug build --out` of the training segments
data_root = 'out/train/'  # `ringaug export --split train --db <train_db> --out`
val_root = 'out/val/'  # `ringaug export --split val --out` (as in the base)
ringaug_seed = 0  # ringaug's augmentation seed (samples are a function of seed, epoch, frame)
ringaug_size = None  # "HxW" of every view (multiples of 32); None: `[export] size` (352x800)
ringaug_config = None  # a ringaug settings file (TOML) overriding configs/default.toml
num_epochs = 24  # as the original (projects/PETR/configs/petr_vovnet_gridmask_p4_800x320.py)

class_names = _base_.class_names  # Car, Pedestrian, Cyclist
point_cloud_range = _base_.point_cloud_range

# ---- Runtime ----
# Deviation: ringaug.mmdet3d registers RingAugTransform and RingAugEpochHook.
custom_imports = dict(
    imports=['projects.PETR.petr', 'ringaug.mmdet3d'], allow_failed_imports=False)
custom_hooks = [dict(type='RingAugEpochHook')]
# Deviation: a checkpoint every epoch, epoch-based logging (the base is iteration-based).
default_hooks = dict(
    checkpoint=dict(by_epoch=True, interval=1, max_keep_ckpts=3, save_last=True))
log_processor = dict(by_epoch=True)

# ---- Train data ----
# Deviation: RingAugTransform replaces LoadMultiViewImageFromFiles + LoadAnnotations3D (+ the
# original's ResizeCropFlipImage and GlobalRotScaleTransImage): it returns the recomposed views
# (uint8, BGR as cv2 decodes the base's JPEGs), their cam2img / lidar2cam / lidar2img and the
# sample's boxes and labels (ann_info replaced; the info's own instances are the raw frame's).
train_pipeline = [
    dict(
        type='RingAugTransform',
        db=train_db,
        seed=ringaug_seed,
        size=ringaug_size,
        config=ringaug_config,
        bgr=True,
        classes=class_names),
    dict(type='ObjectRangeFilter', point_cloud_range=point_cloud_range),
    dict(type='ObjectNameFilter', classes=class_names),
    # Deviation: context_name and timestamp in the meta (which frame a sample came from).
    dict(
        type='Pack3DDetInputs',
        keys=['img', 'gt_bboxes_3d', 'gt_labels_3d'],
        meta_keys=_base_.default_meta_keys + ('context_name', 'timestamp'))
]
train_dataloader = dict(
    num_workers=4,
    persistent_workers=True,  # the epoch still reaches them (RingAugEpochHook)
    # Deviation: shuffled per epoch as the original (the base reads a pre-shuffled file in order).
    sampler=dict(type='DefaultSampler', shuffle=True),
    dataset=dict(
        data_root=data_root,
        ann_file='infos/train.json',
        pipeline=train_pipeline,
        # As the base (keep every frame): also required here, since the dataset's own empty-GT
        # test reads the raw frame's labels, not the recomposed sample's.
        filter_empty_gt=False))
val_dataloader = dict(dataset=dict(data_root=val_root))
test_dataloader = val_dataloader

# ---- Schedule ----
# Deviation: the original's epoch-based schedule (the base's is one iteration-based pass over
# the cached epochs): 500-iteration linear warm-up, cosine by epoch over num_epochs.
param_scheduler = [
    dict(
        type='LinearLR',
        start_factor=1.0 / 3,
        begin=0,
        end=500,
        by_epoch=False),
    dict(
        type='CosineAnnealingLR',
        T_max=num_epochs,
        begin=0,
        end=num_epochs,
        by_epoch=True)
]
train_cfg = dict(
    _delete_=True,
    type='EpochBasedTrainLoop',
    max_epochs=num_epochs,
    val_interval=num_epochs)
